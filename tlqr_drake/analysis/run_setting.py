"""What a sweep's numbers were made with: the replan solver, the trigger, the conventions.

Every table and page compares algorithms with MPC, so it says how MPC (and
every replan) was solved and which trigger T-LQR2 used, read from the
scenario text the store keeps. A capped or one-iteration solver is named in
figure legends too (``legend_title``): its MPC is an approximation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from tlqr_drake.core.conventions import describe
from tlqr_drake.core.robot_description import stored_scenario
from tlqr_drake.core.scenario import ScenarioError
from tlqr_drake.core.solver_labels import is_converged, solver_label

#: What each solver label means, for the pages.
_SOLVER_MEANING = {
    "sqp": "SQP iterated to its tolerance, warm started from the shifted plan",
    "snopt": "SNOPT on the nonlinear program, to its tolerances",
    "ipopt": "Ipopt on the nonlinear program, to its tolerances",
    "rti": "one SQP iteration from the shifted plan (real-time iteration): approximate MPC",
}


@dataclass(frozen=True)
class RunSetting:
    """The replan solver's label and the trigger of one sweep's scenario."""

    replan_solver: str
    converged: bool
    trigger_rule: str
    threshold: float
    criterion: str
    scope: str
    #: the cost convention and the LQR's linearization point, in words
    conventions: str = ""

    def solver_text(self) -> str:
        meaning = _SOLVER_MEANING.get(self.replan_solver)
        if meaning is None:  # sqp:N
            cap = self.replan_solver.partition(":")[2]
            meaning = f"at most {cap} SQP iterations a replan: approximate MPC"
        return f"`{self.replan_solver}` ({meaning})"

    def markdown(self) -> str:
        """One line for a page or a summary table."""
        line = (f"Replan solver {self.solver_text()}; trigger `{self.trigger_rule}` "
                f"(threshold {self.threshold:g}, {self.criterion.replace('_', '-')}, "
                f"{self.scope} scope).")
        return line + (f" Conventions: {self.conventions}." if self.conventions else "")

    def legend_title(self) -> str:
        """'' for a converged solver; else the solver, for figure legends."""
        return "" if self.converged else f"replans: {self.replan_solver}"


def run_setting(manifest: Mapping[str, Any]) -> RunSetting | None:
    """The setting of the manifest's scenario; None if its stored text no longer parses.

    Read without importing the robot the store names (a store is data).
    """
    try:
        scenario = stored_scenario(manifest["scenario_text"], manifest["scenario_name"],
                                   manifest.get("robot"))
    except ScenarioError:
        return None
    replan, trigger = scenario.solvers.replan, scenario.trigger
    return RunSetting(solver_label(replan), is_converged(replan), trigger.rule,
                      float(trigger.threshold), trigger.criterion, trigger.scope,
                      describe(scenario.conventions))
