"""The recursions over a horizon, compiled (Numba): Riccati, state sensitivities, costates.

Each is a loop over 10-100 steps of products of 2x2 to 12x12 matrices. In
numpy every step costs a dozen calls of about a microsecond each whatever the
sizes, so these loops were a fifth of a converged car MPC step; compiled, a
step costs what its arithmetic does. The algorithms are the textbook ones and
the tests hold each against a plain numpy loop of the same recursion.

Compiled on first use and cached next to this file (``cache=True``), so a new
process loads them instead (about 0.3 s, mostly LLVM's start-up, paid by the
first call); workers forked from the warm fork server inherit them loaded.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def riccati(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray,
            Qf: np.ndarray) -> np.ndarray:
    """Finite-horizon discrete LQR gains L_t (delta u = -L_t delta x), K recursions at once.

    L_t = (R + B_t' P_{t+1} B_t)^-1 B_t' P_{t+1} A_t,
    P_t = A_t' P_{t+1} A_t - (B_t' P_{t+1} A_t)' L_t + Q,  P_H = Qf.

    Args:
        A: (H, K, n, n), B: (H, K, n, m), C-contiguous; Q (n, n), R (m, m), Qf (n, n).
    Returns:
        (H, K, m, n).

    Raises:
        numpy.linalg.LinAlgError: R + B' P B is singular (no control cost).
    """
    H, K, n, m = B.shape
    gains = np.empty((H, K, m, n))
    # Products of these few-by-few matrices as plain loops: a BLAS call costs
    # about a microsecond whatever its size (the car's recursion 3x faster).
    P, PA, PB = np.empty((n, n)), np.empty((n, n)), np.empty((n, m))
    coupling, S = np.empty((m, n)), np.empty((m, m))
    APA, CL = np.empty((n, n)), np.empty((n, n))
    for k in range(K):
        P[:] = Qf
        for t in range(H - 1, -1, -1):
            At, Bt = A[t, k], B[t, k]
            _product(P, At, PA)
            _product(P, Bt, PB)
            _product(Bt.T, PA, coupling)
            _product(Bt.T, PB, S)
            L = np.linalg.solve(R + S, coupling)
            gains[t, k] = L
            _product(At.T, PA, APA)
            _product(coupling.T, L, CL)
            for i in range(n):       # P = A'PA - coupling'L + Q, symmetrized
                for j in range(n):
                    P[i, j] = 0.5 * ((APA[i, j] - CL[i, j] + Q[i, j])
                                     + (APA[j, i] - CL[j, i] + Q[j, i]))
    return gains


@njit(cache=True)
def _product(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = a @ b (a may be a transposed view)."""
    for i in range(a.shape[0]):
        for j in range(b.shape[1]):
            total = 0.0
            for k in range(a.shape[1]):
                total += a[i, k] * b[k, j]
            out[i, j] = total


@njit(cache=True)
def sensitivities(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """G (H + 1, M, n, H M m): how each control moves each later state, to first order.

    dx_0 = 0 and dx_{t+1} = A_t dx_t + B_t du_t for each agent on its own
    (an agent's controls move only its own states): column (s, j, l) of G is
    zero up to step s, B_s's column l at s + 1, then carried by A.

    Args:
        A: (H, M, n, n), B: (H, M, n, m), each agent's own step Jacobians.
    """
    H, M, n, m = B.shape
    Mm = M * m
    G = np.zeros((H + 1, M, n, H * Mm))
    for j in range(M):
        for t in range(H):
            own = t * Mm + j * m
            G[t + 1, j, :, own:own + m] = B[t, j]
            # The earlier controls of agent j, carried by A_t: row by row, columns
            # innermost (one run of t m columns for one agent, so the loop vectorizes).
            runs, width = (1, t * m) if M == 1 else (t, m)
            for i in range(n):
                for k in range(n):
                    a = A[t, j, i, k]
                    for s in range(runs):
                        first = s * Mm + j * m
                        for l in range(first, first + width):
                            G[t + 1, j, i, l] += a * G[t, j, k, l]
    return G


@njit(cache=True)
def costates(A: np.ndarray, grad_x: np.ndarray) -> np.ndarray:
    """lambda_t = dJ/dx_t (H + 1, M, n) backward from the terminal state, for t >= 1:
    lambda_H = grad_x_H, lambda_t = grad_x_t + A_t' lambda_{t+1} (lambda_0 is left 0).

    Args:
        A: (H, M, n, n) each agent's own step Jacobians; grad_x: (H + 1, M, n).
    """
    H, M, n, _ = A.shape
    out = np.zeros((H + 1, M, n))
    out[H] = grad_x[H]
    for t in range(H - 1, 0, -1):
        for j in range(M):
            for i in range(n):
                total = grad_x[t, j, i]
                for k in range(n):
                    total += A[t, j, k, i] * out[t + 1, j, k]
                out[t, j, i] = total
    return out
