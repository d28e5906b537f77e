"""The planar quadrotor under the paper's four algorithms at one noise level (docs/own-robot.md).

Run from anywhere: this folder goes on sys.path so that the scenario's
``robot: planar_quadrotor:PLANAR_QUADROTOR`` imports. Every algorithm sees the same noise.
"""

import sys
from pathlib import Path

from tlqr_drake import run_example

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    sys.exit(run_example(str(HERE / "planar_quadrotor.yaml"), __doc__))
