"""The car-like robot among ellipsoidal obstacles (supplement) at one noise level
under all four algorithms, one figure of paths with the ellipses drawn.

Every algorithm sees the same noise sequence (same seed), so the paths differ
only by how each algorithm reacts to it. With --noise-paths it also draws the
supplement's figure: a panel per algorithm, a path per noise level.
"""

import sys

from tlqr_drake import run_example

if __name__ == "__main__":
    sys.exit(run_example("car_obstacles", __doc__))
