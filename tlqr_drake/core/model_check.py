"""A robot's step on every scalar type the framework uses, and the common mistakes named.

The planner calls the step on symbolic Expressions, the gains on AutoDiffXd,
the SQP on complex numbers, the simulation on floats. A step written with
``math.cos``, a Python ``if`` on the state or ``np.array(..., dtype=float)``
works on floats and fails on the others, deep inside the planner. ``probe``
evaluates the step once on each type when a scenario loads and turns those
failures into one line naming the robot and the mistake, so every command
(simulate, sweep, check) refuses the scenario with that line before anything runs.
"""

from __future__ import annotations

import re
import warnings

import numpy as np

from tlqr_drake.core.models import RobotModel


class ModelError(ValueError):
    """The robot's step fails on a scalar type the framework needs (one line)."""


#: (text in the error, what the step does wrong and what to write instead).
MISTAKES = (
    ("must be real number, not",
     "calls a math.* function (math.cos, math.sqrt, ...) on {kind} values; use the numpy "
     "one (np.cos, np.sqrt), which works on every scalar type"),
    ("__bool__",
     "branches on the state with a Python if/and/or/min/max (a comparison of symbolic "
     "values is a Formula, not a bool); write it without branching on the state (a "
     "smooth expression), or make a fixed choice a parameter"),
    ("float() argument must be",
     "converts {kind} values to float (np.array(..., dtype=float), np.zeros(n) filled in "
     "entry by entry, or float(...)); build the result with np.array([...]) and no dtype"),
    ("discards the imaginary part",
     "converts complex values to float (np.array(..., dtype=float), np.zeros(n) filled in "
     "entry by entry, float(...) or a math.* function), which loses the complex-step "
     "derivatives; use numpy functions and np.array([...]) with no dtype"),
)


def diagnosis(error: BaseException) -> str | None:
    """What a step did wrong, from the error it raised on a scalar type (None: not known)."""
    text = " ".join(str(error).split())
    for needle, meaning in MISTAKES:
        if needle in text:
            kind = ("AutoDiffXd" if "AutoDiffXd" in text else
                    "symbolic" if re.search(r"Variable|Expression|Formula", text) else "non-float")
            return meaning.format(kind=kind)
    return None


def _symbolic(n: int, m: int):
    from pydrake.symbolic import MakeVectorVariable

    return MakeVectorVariable(n, "x"), MakeVectorVariable(m, "u")


def _autodiff(x: np.ndarray, u: np.ndarray):
    from pydrake.autodiffutils import InitializeAutoDiff

    z = InitializeAutoDiff(np.concatenate([x, u]))[:, 0]
    return z[:len(x)], z[len(x):]


def scalar_types(model: RobotModel) -> tuple[str, ...]:
    """The scalar types the framework evaluates this robot's step on."""
    return ("float", "AutoDiffXd", "symbolic", "complex") if model.symbolic else (
        "float", "AutoDiffXd")


def evaluate(model: RobotModel, kind: str, x: np.ndarray, u: np.ndarray,
             parameters: np.ndarray, dt: float) -> np.ndarray:
    """The step at (x, u) on ``kind`` values, its failures as a ModelError of one line."""
    n, m = model.num_states, model.num_inputs
    if kind == "AutoDiffXd":
        x, u = _autodiff(x, u)
    elif kind == "symbolic":
        x, u = _symbolic(n, m)
    elif kind == "complex":
        x = x + 1e-20j * np.arange(1, n + 1)
    function = "derivatives function" if model.continuous else "step function"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", np.exceptions.ComplexWarning)
            with np.errstate(invalid="ignore"):
                out = np.asarray(model.step(x, u, parameters, dt))
    except Exception as error:  # noqa: BLE001 - whatever the user's function raised
        cause = diagnosis(error)
        detail = " ".join(str(error).split())[:160]
        if cause is None:
            raise ModelError(f"robot {model.name!r}: the {function} fails on {kind} values: "
                             f"{type(error).__name__}: {detail}") from None
        raise ModelError(f"robot {model.name!r}: the {function} {cause} "
                         f"({type(error).__name__}: {detail})") from None
    if out.shape != (n,):
        raise ModelError(f"robot {model.name!r}: the step returns shape {out.shape} on {kind} "
                         f"values; expected ({n},), one entry per state {model.state_names}")
    return out


def probe(model: RobotModel, parameters: np.ndarray, x: np.ndarray, dt: float) -> None:
    """Evaluate the step at x with zero controls on every scalar type it must take.

    Raises:
        ModelError: one line naming the robot and, for the common mistakes, the cause.
    """
    u = np.zeros(model.num_inputs)
    for kind in scalar_types(model):
        out = evaluate(model, kind, x, u, parameters, dt)
        if kind == "float" and not np.all(np.isfinite(out)):
            raise ModelError(f"robot {model.name!r}: the step returns non-finite values "
                             f"{out.tolist()} at x = {np.asarray(x).tolist()}, u = 0")
