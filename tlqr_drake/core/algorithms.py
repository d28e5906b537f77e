"""The algorithm registry: every algorithm is the same loop with three knobs.

Nothing else in the code branches on an algorithm's name: the diagram reads
these settings.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Algorithm:
    """Settings of the closed loop.

    Attributes:
        name: command-line name.
        label: name in figures (single agent).
        team_label: name in figures for a team (the paper's MT- prefix).
        short_horizon: plan over min(H_c, T - t) instead of T - t.
        replan: ``never``, ``threshold`` (the cost-deviation trigger) or
            ``every_step``.
        feedback: track the plan with LQR gains (False: apply it open loop).
    """

    name: str
    label: str
    team_label: str
    short_horizon: bool
    replan: str
    feedback: bool

    def display_name(self, num_agents: int) -> str:
        return self.team_label if num_agents > 1 else self.label


ALGORITHMS: dict[str, Algorithm] = {a.name: a for a in (
    Algorithm("tlqr", "T-LQR", "MT-LQR", short_horizon=False, replan="never", feedback=True),
    Algorithm("tlqr2", "T-LQR2", "MT-LQR2", short_horizon=False, replan="threshold",
              feedback=True),
    Algorithm("mpc", "MPC", "MPC", short_horizon=False, replan="every_step", feedback=False),
    Algorithm("mpc-sh", "MPC-SH", "MPC-SH", short_horizon=True, replan="every_step",
              feedback=False),
    # T-LQR2 on H_c-step plans: the paper's J_thresh x H_c study varies both.
    Algorithm("tlqr2-sh", "T-LQR2-SH", "MT-LQR2-SH", short_horizon=True,
              replan="threshold", feedback=True),
)}

#: The paper's four algorithms, the default of examples and sweeps.
PAPER_ALGORITHMS: tuple[str, ...] = ("tlqr", "tlqr2", "mpc", "mpc-sh")

#: What the others are measured against, run by run: full-horizon MPC, the
#: paper's baseline (tables pair every cell with it under common noise).
REFERENCE_ALGORITHM: str = "mpc"


def get_algorithm(name: str) -> Algorithm:
    """The registered algorithm; ValueError naming the allowed ones."""
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise ValueError(
            f"algorithm: unknown {name!r}; choose one of {list(ALGORITHMS)}") from None
