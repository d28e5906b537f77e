"""A robot module that records being imported: reading a store must never import it."""

import os

from tlqr_drake.core.models.car import CAR

os.environ["RECORDING_ROBOT_IMPORTED"] = "1"
MODEL = CAR
