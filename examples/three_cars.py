"""Three car-like robots (the paper's Table 2) under MT-LQR, MT-LQR2, MPC and MPC-SH.

The team plans one joint nominal with the inter-agent penalty; under MT-LQR
each car then tracks its own slice with its own LQR and the team never
communicates, MT-LQR2 communicates only when the joint trigger fires, MPC and
MPC-SH replan (communicate) every step. Every algorithm sees the same noise.
"""

import sys

from tlqr_drake import run_example

if __name__ == "__main__":
    sys.exit(run_example("three_cars", __doc__))
