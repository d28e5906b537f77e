"""The names a replan (or initial) solver goes by on command lines, tables and legends.

A solver choice is a family name, optionally with an iteration cap:
``snopt``, ``ipopt``, ``sqp`` (SQP iterated to its tolerance, warm started
from the shifted plan), ``sqp:N`` (at most N SQP iterations: an approximate
MPC, named as such wherever its results appear) and ``rti`` (one iteration,
the real-time iteration). ``solver_label`` gives the same name back from a
scenario's ``solvers:`` entry, so a table made from a store says which
variant made it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from tlqr_drake.core.scenario import SolverSpec

#: Solver families a scenario's ``solvers:`` may name.
SOLVERS = ("ipopt", "snopt", "sqp", "rti")
#: The option that caps SQP iterations (``sqp:N``).
ITERATION_CAP = "max_iterations"


def parse_solver_choice(text: str, where: str = "--replan-solver") -> tuple[str, int | None]:
    """(family, iteration cap or None) of ``snopt|ipopt|sqp|sqp:N|rti``.

    Raises:
        ValueError: naming ``where`` and the allowed forms.
    """
    name, _, cap = str(text).partition(":")
    allowed = f"one of {list(SOLVERS)}, or sqp:N for at most N SQP iterations"
    if name not in SOLVERS:
        raise ValueError(f"{where}: {text!r} is not a solver; {allowed}")
    if not cap:
        if text.endswith(":"):
            raise ValueError(f"{where}: {text!r} gives no iteration count; {allowed}")
        return name, None
    if name != "sqp":
        raise ValueError(f"{where}: {text!r}: only sqp takes an iteration cap; {allowed}")
    if not cap.isdigit() or int(cap) < 1:
        raise ValueError(f"{where}: {text!r}: the cap must be an integer >= 1; {allowed}")
    return name, int(cap)


def solver_label(spec: "SolverSpec") -> str:
    """``sqp`` (converged), ``sqp:N`` (capped), ``rti``, ``snopt`` or ``ipopt``."""
    if spec.solver == "sqp" and ITERATION_CAP in spec.options:
        return f"sqp:{int(spec.options[ITERATION_CAP])}"
    return spec.solver


def is_converged(spec: "SolverSpec") -> bool:
    """Whether the solver iterates to its tolerance (no cap, not the one-step rti)."""
    return spec.solver != "rti" and ITERATION_CAP not in spec.options
