"""One discrete update of a robot system at a given state and input (test helper)."""

import numpy as np


def discrete_update(robot, x: np.ndarray, u: np.ndarray, w: np.ndarray | None = None):
    """x+ of ``robot`` from state x under control u and optional actuator noise w."""
    context = robot.CreateDefaultContext()
    context.SetDiscreteState(x)
    robot.get_control_input_port().FixValue(context, u)
    if w is not None:
        robot.get_actuator_noise_input_port().FixValue(context, w)
    return robot.EvalUniquePeriodicDiscreteUpdate(context).get_vector().CopyToVector()
