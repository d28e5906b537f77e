"""The car-like robot at one noise level under all four algorithms, one figure of paths.

Every algorithm sees the same noise sequence (same seed), so the paths differ
only by how each algorithm reacts to it.
"""

import sys

from tlqr_drake import run_example

if __name__ == "__main__":
    sys.exit(run_example("car", __doc__))
