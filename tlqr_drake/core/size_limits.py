"""Upper bounds on what one command may allocate: runs, steps, agents, YAML size, memory.

Checked before anything is built, so a typo such as ``--epsilons 0:1:1e-9`` or
``horizon: 1000000`` is one error naming the field and the limit instead of
gigabytes of memory. The defaults are far above the paper's sizes; a larger
study raises one with ``--limit NAME=N`` (``SizeLimits.raised``).

Memory is estimated from the sizes before anything is built
(``run_memory_bytes``): a run builds one optimization program per plan
length it meets (cached), and their memory grows with the summed lengths
times the team's state and input dimension. An algorithm that replans at
every step over the remaining horizon (MPC) meets every length 1..T, and a
program's memory grows with the square of its length, so the run's grows as
T^3: that, not the horizon itself, is what ate 23 GB at T = 9999. The estimate is the worst case (every length built); the default
memory limit is three quarters of this machine's memory.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field

from tlqr_drake.core.algorithms import Replan, get_algorithm

#: Resident memory of one program of L plan steps and dimension d (states +
#: inputs of every agent, plus one per pair of agents): LINEAR * d * L +
#: QUADRATIC * (d * L)^2 bytes (the QP of an SQP replan holds matrices of
#: (d L)^2 entries). Fitted to the car (d = 6) with MPC and SQP replans at
#: T = 35, 70, 140, 280: 17, 62, 316 and 1911 MB above the worker's start
#: (fit: 2742 and 5.1); rounded up.
PROGRAM_BYTES_LINEAR = 3_000
PROGRAM_BYTES_QUADRATIC = 6
#: A worker's resident memory before it builds anything (Python, numpy, Drake):
#: measured 257 MB; rounded up.
WORKER_BASE_BYTES = 300 * 2**20


def _machine_memory_mb() -> int:
    """Three quarters of the physical memory, in MB (the default memory limit)."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        total = 8 * 2**30
    return max(1, int(0.75 * total / 2**20))


class LimitExceeded(ValueError):
    """An input is larger than its size limit."""


@dataclass(frozen=True)
class SizeLimits:
    """The bounds, each raised on the command line by ``--limit NAME=N``.

    Attributes:
        runs: runs in one sweep (the whole grid).
        grid_values: values in one ``--epsilons`` / ``--thresholds`` list.
        horizon: T and H_c, in steps.
        agents: robots in one team.
        yaml_values: scalars in a scenario file, YAML aliases expanded.
        file_bytes: size of a scenario file.
        memory_mb: estimated memory of a sweep's workers (or one simulate run),
            MB; default three quarters of this machine's memory.
    """

    runs: int = 1_000_000
    grid_values: int = 10_000
    horizon: int = 10_000
    agents: int = 64
    yaml_values: int = 100_000
    file_bytes: int = 1_000_000
    memory_mb: int = field(default_factory=_machine_memory_mb)

    def raised(self, assignment: str) -> "SizeLimits":
        """A copy with one limit changed, from ``NAME=N`` (``grid-values=20000``)."""
        name, _, value = assignment.partition("=")
        key = name.strip().replace("-", "_")
        names = [f.name for f in dataclasses.fields(self)]
        if key not in names:
            raise ValueError(f"unknown limit {name.strip()!r}; limits: "
                             f"{', '.join(n.replace('_', '-') for n in names)}")
        try:
            number = int(value)
        except ValueError:
            raise ValueError(f"{name.strip()}={value!r}: the limit must be an integer") from None
        if number < 1:
            raise ValueError(f"{name.strip()}={number}: the limit must be >= 1")
        return dataclasses.replace(self, **{key: number})

    def check(self, name: str, field: str, value: int, unit: str = "") -> None:
        """Raise LimitExceeded naming ``field`` when ``value`` is above limit ``name``."""
        limit = getattr(self, name)
        if value > limit:
            raise LimitExceeded(
                f"{field}: {value}{unit} exceeds the limit {limit} "
                f"(raise it with --limit {name.replace('_', '-')}=N)")


def plan_lengths(algorithm: str, horizon: int, control_horizon: int) -> list[int]:
    """The lengths of the programs a run of ``algorithm`` may build (worst case).

    Programs are cached by length: the first plan has T steps; a replan at
    step t >= 1 plans T - t steps (min(H_c, T - t) when short-horizon, with a
    second kind of program for a cost-to-go terminal).
    """
    spec = get_algorithm(algorithm)
    if spec.replan == Replan.NEVER:
        return [horizon]
    if not spec.short_horizon:
        return list(range(1, horizon + 1))
    kinds = 1 if spec.terminal == "goal" else 2
    return [horizon] + kinds * list(range(1, min(control_horizon, horizon - 1) + 1))


def run_memory_bytes(algorithm: str, horizon: int, control_horizon: int, num_states: int,
                     num_inputs: int, agents: int) -> int:
    """Estimated peak memory of one worker running ``algorithm`` (worst case)."""
    d = agents * (num_states + num_inputs) + agents * (agents - 1) // 2
    return WORKER_BASE_BYTES + sum(
        PROGRAM_BYTES_LINEAR * d * length + PROGRAM_BYTES_QUADRATIC * (d * length) ** 2
        for length in plan_lengths(algorithm, horizon, control_horizon))


def check_memory(limits: SizeLimits, algorithms, horizon: int, control_horizons,
                 num_states: int, num_inputs: int, agents: int, workers: int = 1) -> None:
    """LimitExceeded unless ``workers`` workers running the sweep fit ``limits.memory_mb``.

    A worker keeps the programs of every algorithm it ran (they are shared
    by plan length), so its estimate is the largest algorithm's.
    """
    worst, name, hc = max(
        (run_memory_bytes(a, horizon, c, num_states, num_inputs, agents), a, c)
        for a in algorithms for c in control_horizons)
    total_mb = workers * worst / 2**20
    if total_mb > limits.memory_mb:
        each = f"{workers} worker(s) x " if workers > 1 else ""
        raise LimitExceeded(
            f"horizon: T = {horizon} steps: a run of {name} builds programs of "
            f"{sum(plan_lengths(name, horizon, hc))} plan steps in all, about {each}"
            f"{worst / 2**20:,.0f} MB, above the memory limit {limits.memory_mb} MB "
            "(raise it with --limit memory-mb=N)")


def default_run_timeout_s(horizon: int, agents: int) -> float:
    """``--run-timeout``'s default: 120 s (a fresh worker's start-up) + 2 s per agent-step.

    Measured on the car (T = 35): 0.6-3 s a run, 22 s for MPC at T = 140,
    so the default is far above a normal run and still ends a hung one.
    """
    return 120.0 + 2.0 * horizon * agents
