"""The algorithm registry: every algorithm is the same loop with three knobs.

Nothing else in the code branches on an algorithm's name: the diagram reads
these settings.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class Replan(enum.StrEnum):
    """When an algorithm replans (``Algorithm.replan``); compare with these, not strings."""

    #: never: track the nominal plan to the end (T-LQR)
    NEVER = "never"
    #: event-triggered: when the scenario's trigger fires (T-LQR2)
    EVENT = "event"
    #: at every step, step 0 included (MPC, MPC-SH)
    EVERY_STEP = "every_step"


#: How a short plan ends (``Algorithm.terminal``).
TERMINALS: tuple[str, ...] = ("goal", "cost-to-go")


@dataclass(frozen=True)
class Algorithm:
    """Settings of the closed loop.

    Attributes:
        name: command-line name.
        label: name in figures (single agent).
        team_label: name in figures for a team (the paper's MT- prefix).
        short_horizon: plan over min(H_c, T - t) instead of T - t.
        replan: ``Replan.NEVER``, ``Replan.EVENT`` (when the scenario's
            trigger fires) or ``Replan.EVERY_STEP``.
        feedback: the gain design that tracks the plan (``lqr``, ``tpfc``, see
            ``gains.GAIN_DESIGNS``), or None to apply it open loop.
        terminal: how a short plan that ends before T ends: ``goal`` (the
            scenario's terminal cost, as the authors' MPC-SH) or ``cost-to-go``
            (the nominal's second-order cost-to-go at its last step).
    """

    name: str
    label: str
    team_label: str
    short_horizon: bool
    replan: Replan
    feedback: str | None
    terminal: str = "goal"

    def display_name(self, num_agents: int) -> str:
        return self.team_label if num_agents > 1 else self.label

    @property
    def ignored_fields(self) -> tuple[str, ...]:
        """Scenario fields (dotted paths, a section covering its fields) the loop never reads.

        The trigger section matters only to an algorithm that replans on the
        trigger's test, ``control_horizon`` only to short-horizon plans, the
        LQR weights only to an algorithm that tracks with LQR gains or tests a
        trigger (which may predict with the nominal's LQR gains). A sweep runs
        an algorithm once over the values of an axis it ignores.
        """
        ignored = []
        if self.feedback != "lqr" and self.replan != Replan.EVENT:
            ignored.append("lqr")
        if self.replan != Replan.EVENT:
            ignored.append("trigger")
        if not self.short_horizon:
            ignored.append("control_horizon")
        return tuple(ignored)

    def ignores(self, path: str) -> bool:
        """Whether the field at ``path`` (e.g. ``trigger.threshold``) cannot change a run."""
        return any(path == field or path.startswith(field + ".") or
                   path.startswith(field + "[") for field in self.ignored_fields)


ALGORITHMS: dict[str, Algorithm] = {a.name: a for a in (
    Algorithm("tlqr", "T-LQR", "MT-LQR", short_horizon=False, replan=Replan.NEVER, feedback="lqr"),
    Algorithm("tlqr2", "T-LQR2", "MT-LQR2", short_horizon=False, replan=Replan.EVENT,
              feedback="lqr"),
    Algorithm("mpc", "MPC", "MPC", short_horizon=False, replan=Replan.EVERY_STEP, feedback=None),
    Algorithm("mpc-sh", "MPC-SH", "MPC-SH", short_horizon=True, replan=Replan.EVERY_STEP,
              feedback=None),
    # T-LQR2 on H_c-step plans: the paper's J_thresh x H_c study varies both.
    Algorithm("tlqr2-sh", "T-LQR2-SH", "MT-LQR2-SH", short_horizon=True,
              replan=Replan.EVENT, feedback="lqr"),
    # The supplement's T-PFC gains (the scenario's own cost, dynamics curvature).
    Algorithm("tpfc", "T-PFC", "MT-PFC", short_horizon=False, replan=Replan.NEVER,
              feedback="tpfc"),
    Algorithm("tpfc2", "T-PFC2", "MT-PFC2", short_horizon=False, replan=Replan.EVENT,
              feedback="tpfc"),
    # Short plans that end in the nominal's cost-to-go instead of the goal cost.
    Algorithm("mpc-sh-ctg", "MPC-SH-CTG", "MPC-SH-CTG", short_horizon=True,
              replan=Replan.EVERY_STEP, feedback=None, terminal="cost-to-go"),
    Algorithm("tlqr2-sh-ctg", "T-LQR2-SH-CTG", "MT-LQR2-SH-CTG", short_horizon=True,
              replan=Replan.EVENT, feedback="lqr", terminal="cost-to-go"),
)}

#: The paper's four algorithms, the default of examples and sweeps.
PAPER_ALGORITHMS: tuple[str, ...] = ("tlqr", "tlqr2", "mpc", "mpc-sh")

#: What the others are measured against, run by run: full-horizon MPC, the
#: paper's baseline (tables pair every cell with it under common noise).
REFERENCE_ALGORITHM: str = "mpc"

#: The paper's noise regimes are stated on T-LQR (tracking, never replanning)
#: and T-LQR2 (tracking with the trigger), each against the reference.
REGIME_TRACKING, REGIME_REPLANNING = "tlqr", "tlqr2"


def tracking_only_algorithms() -> tuple[str, ...]:
    """Full-horizon algorithms that track one plan and never replan (T-LQR, T-PFC)."""
    return tuple(a.name for a in ALGORITHMS.values()
                 if a.replan == Replan.NEVER and a.feedback is not None and not a.short_horizon)


def get_algorithm(name: str) -> Algorithm:
    """The registered algorithm; ValueError naming the allowed ones."""
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise ValueError(
            f"algorithm: unknown {name!r}; choose one of {list(ALGORITHMS)}") from None
