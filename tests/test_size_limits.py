"""The memory estimate bounds a run before anything is built, and --run-timeout's default."""

import pytest

from tlqr_drake.core.size_limits import (
    PROGRAM_BYTES_LINEAR, PROGRAM_BYTES_QUADRATIC, WORKER_BASE_BYTES, LimitExceeded,
    SizeLimits, check_memory, default_run_timeout_s, plan_lengths, run_memory_bytes)


def _distinct_lengths(algorithm, T, hc):
    """The plan lengths a run can meet, by walking its steps (the oracle): the first
    plan, then a replan at every step t >= 1 (the worst case)."""
    lengths = {T}
    if algorithm != "tlqr":
        for t in range(1, T):
            lengths.add(min(hc, T - t) if algorithm == "mpc-sh" else T - t)
    return lengths


@pytest.mark.parametrize("algorithm", ["tlqr", "tlqr2", "mpc", "mpc-sh"])
@pytest.mark.parametrize("T, hc", [(35, 7), (9, 20), (1, 1), (8, 7)])
def test_the_programs_are_the_distinct_lengths_a_run_can_meet(algorithm, T, hc):
    assert sorted(plan_lengths(algorithm, T, hc)) == sorted(_distinct_lengths(algorithm, T, hc))


def test_the_estimate_scales_with_the_team_dimension_and_refuses_in_one_line():
    one = run_memory_bytes("mpc", 100, 7, 4, 2, 1) - WORKER_BASE_BYTES
    three = run_memory_bytes("mpc", 100, 7, 4, 2, 3) - WORKER_BASE_BYTES
    closed_form = (PROGRAM_BYTES_LINEAR * 6 * 100 * 101 / 2          # sum of L
                   + PROGRAM_BYTES_QUADRATIC * 36 * 100 * 101 * 201 / 6)  # sum of L^2
    assert one == closed_form
    d = 3 * 6 + 3                                  # 3 agents x (n + m), plus 3 pairs
    assert three == (PROGRAM_BYTES_LINEAR * d * 100 * 101 / 2
                     + PROGRAM_BYTES_QUADRATIC * d * d * 100 * 101 * 201 / 6)
    limits = SizeLimits(memory_mb=1000)
    check_memory(limits, ["tlqr", "mpc"], 100, [7], 4, 2, 1)      # ~456 MB: fits
    with pytest.raises(LimitExceeded) as refused:
        check_memory(limits, ["tlqr", "mpc"], 100, [7], 4, 2, 1, workers=3)
    assert str(refused.value) == (
        "horizon: T = 100 steps: a run of mpc builds programs of 5050 plan steps in all, "
        "about 3 worker(s) x 456 MB, above the memory limit 1000 MB (raise it with "
        "--limit memory-mb=N)")
    check_memory(limits.raised("memory-mb=1500"), ["mpc"], 100, [7], 4, 2, 1, workers=3)


def test_the_default_run_timeout_grows_with_the_horizon_and_the_team():
    assert default_run_timeout_s(35, 1) == 190.0
    assert default_run_timeout_s(35, 3) == 330.0
