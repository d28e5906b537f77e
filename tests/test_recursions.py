"""The compiled horizon recursions against plain numpy loops of their definitions."""

import numpy as np
import pytest

from tlqr_drake.core import recursions

SHAPES = [(7, 1, 4, 2), (6, 3, 4, 2), (5, 1, 12, 4), (1, 2, 3, 1)]


def _random(H, M, n, m, seed):
    rng = np.random.default_rng(seed)
    A = np.eye(n) + 0.3 * rng.standard_normal((H, M, n, n))
    B = rng.standard_normal((H, M, n, m))
    return A, B, rng


def _spd(rng, k):
    X = rng.standard_normal((k, k))
    return X @ X.T + 0.1 * np.eye(k)


@pytest.mark.parametrize("H, M, n, m", SHAPES)
def test_riccati_is_the_textbook_recursion(H, M, n, m):
    A, B, rng = _random(H, M, n, m, seed=H + n)
    Q, R, Qf = _spd(rng, n), _spd(rng, m), _spd(rng, n)
    gains = recursions.riccati(A, B, Q, R, Qf)
    for j in range(M):
        P = Qf
        for t in reversed(range(H)):
            At, Bt = A[t, j], B[t, j]
            L = np.linalg.solve(R + Bt.T @ P @ Bt, Bt.T @ P @ At)
            np.testing.assert_allclose(gains[t, j], L, rtol=1e-11, atol=1e-12)
            P = Q + At.T @ P @ (At - Bt @ L)


def test_riccati_without_control_cost_on_an_unactuated_robot_is_refused():
    A = np.ones((3, 1, 2, 2))
    with pytest.raises(np.linalg.LinAlgError):
        recursions.riccati(A, np.zeros((3, 1, 2, 1)), np.eye(2), np.zeros((1, 1)), np.eye(2))


@pytest.mark.parametrize("H, M, n, m", SHAPES)
def test_sensitivities_are_the_linearized_rollout_of_each_control(H, M, n, m):
    A, B, _ = _random(H, M, n, m, seed=2 * H + m)
    G = recursions.sensitivities(A, B)
    assert G.shape == (H + 1, M, n, H * M * m)
    for column in range(H * M * m):
        du = np.zeros(H * M * m)
        du[column] = 1.0
        du = du.reshape(H, M, m)
        dx = np.zeros((H + 1, M, n))
        for t in range(H):
            dx[t + 1] = np.einsum("jik,jk->ji", A[t], dx[t]) + np.einsum("jik,jk->ji", B[t], du[t])
        np.testing.assert_allclose(G[..., column], dx, rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("H, M, n, m", SHAPES)
def test_costates_run_backward_from_the_terminal_gradient(H, M, n, m):
    A, _, rng = _random(H, M, n, m, seed=3 * H + n)
    grad = rng.standard_normal((H + 1, M, n))
    out = recursions.costates(A, grad)
    expected = np.zeros((H + 1, M, n))
    expected[H] = grad[H]
    for t in range(H - 1, 0, -1):
        expected[t] = grad[t] + np.einsum("jki,jk->ji", A[t], expected[t + 1])
    np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-13)
    assert not out[0].any()


@pytest.mark.parametrize("H, M, n, m", SHAPES + [(1, 1, 1, 1), (4, 3, 1, 1), (3, 1, 2, 3)])
def test_the_condensed_hessian_is_the_stage_blocks_carried_through_the_sensitivities(
        H, M, n, m):
    # Oracle: sum_t [G_t; E_t]' P_t [G_t; E_t] with dense products, where G_t is
    # the linearized rollout above and E_t picks step t's controls.
    A, B, rng = _random(H, M, n, m, seed=5 * H + n + m)
    Mn, Mm, N = M * n, M * m, H * M * m
    blocks = rng.standard_normal((H + 1, Mn + Mm, Mn + Mm))
    blocks = blocks + blocks.transpose(0, 2, 1)
    G = recursions.sensitivities(A, B)
    expected = np.zeros((N, N))
    for t in range(H + 1):
        S = np.zeros((Mn + Mm, N))
        S[:Mn] = G[t].reshape(Mn, N)
        if t < H:
            S[Mn:, t * Mm:(t + 1) * Mm] = np.eye(Mm)
        expected += S.T @ blocks[t] @ S
    hessian = recursions.condensed_hessian(A, B, G, blocks)
    np.testing.assert_allclose(hessian, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    assert np.array_equal(hessian, hessian.T)
