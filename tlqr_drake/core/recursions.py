"""The recursions over a horizon, compiled (Numba): Riccati, state sensitivities, costates,
and the condensed QP's Hessian.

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


@njit(cache=True)
def condensed_hessian(A: np.ndarray, B: np.ndarray, G: np.ndarray,
                      blocks: np.ndarray) -> np.ndarray:
    """sum_t [G_t; E_t]' P_t [G_t; E_t] over stage blocks P_t of (x_t, u_t): the QP's
    Hessian in the controls, by one backward recursion.

    With S_t = Pxx_t + A_t' S_{t+1} A_t (S_H = Pxx_H), the curvature that x_t's
    own cost and the later states' costs put on x_t, and
    V_c = A_c' S_{c+1} B_c + Pxu_c, the blocks are
    H[c, c] = B_c' S_{c+1} B_c + Puu_c and H[s, c] = G_c[:, s]' V_c for s < c
    (G_c[:, s] = A_{c-1} ... A_{s+1} B_s carries u_s to x_c). That is
    O(H (M n)^3 + H^2 M n m^2) work against the O(H^2 (M n)^2 H M m) of
    forming G' Pxx G (only the upper triangle is formed, then mirrored).

    Args:
        A: (H, M, n, n), B: (H, M, n, m), each agent's own step Jacobians.
        G: (H + 1, M, n, H M m), ``sensitivities(A, B)``.
        blocks: (H + 1, M (n + m), M (n + m)) symmetric stage blocks over
            (x_t, u_t), states first (the terminal step's control part unused).
    """
    H, M, n, m = B.shape
    Mn, Mm = M * n, M * m
    N = H * Mm
    hessian = np.zeros((N, N))
    S = np.empty((Mn, Mn))
    S[:] = blocks[H, :Mn, :Mn]
    SB, SA = np.empty((Mn, Mm)), np.empty((Mn, Mn))
    V, ASA = np.empty((Mn, Mm)), np.empty((Mn, Mn))
    # Loops ordered so the innermost runs along contiguous memory.
    for c in range(H - 1, -1, -1):
        # S B_c and S A_c (S = S_{c+1}): the dynamics are block diagonal over the agents.
        SB[:] = 0.0
        SA[:] = 0.0
        for r in range(Mn):
            for k in range(M):
                for i in range(n):
                    value = S[r, k * n + i]
                    for l in range(m):
                        SB[r, k * m + l] += value * B[c, k, i, l]
                    for q in range(n):
                        SA[r, k * n + q] += value * A[c, k, i, q]
        V[:] = blocks[c, :Mn, Mn:]
        ASA[:] = blocks[c, :Mn, :Mn]
        first = c * Mm
        for j in range(M):
            for i in range(n):
                for p in range(n):
                    a = A[c, j, i, p]
                    for col in range(Mm):
                        V[j * n + p, col] += a * SB[j * n + i, col]
                    for col in range(Mn):
                        ASA[j * n + p, col] += a * SA[j * n + i, col]
            for l in range(m):
                row = first + j * m + l
                for col in range(Mm):
                    hessian[row, first + col] = blocks[c, Mn + j * m + l, Mn + col]
                for i in range(n):
                    b = B[c, j, i, l]
                    for col in range(Mm):
                        hessian[row, first + col] += b * SB[j * n + i, col]
            # Rows of the earlier steps s < c: agent j's controls move only its own states.
            for i in range(n):
                for s in range(c):
                    for l in range(m):
                        g = G[c, j, i, s * Mm + j * m + l]
                        row = s * Mm + j * m + l
                        for col in range(Mm):
                            hessian[row, first + col] += g * V[j * n + i, col]
        for i in range(Mn):          # S_c = Pxx_c + A_c' S_{c+1} A_c, symmetrized
            for k in range(Mn):
                S[i, k] = 0.5 * (ASA[i, k] + ASA[k, i])
    for i in range(N):               # the lower triangle from the upper
        for k in range(i):
            hessian[i, k] = hessian[k, i]
    return hessian
