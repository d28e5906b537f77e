"""What a nominal close to an active-set change does to a linear law's order: an exact scalar case.

Two steps, x1 = x0 + u0 + eps w1, x2 = x1 + u1, cost r u0^2 + r u1^2 +
q (x2 - g)^2, the second control bounded, u1 <= b, and x0 = eps w0 (w0, w1
standard normal). On the nominal (eps = 0) u1 is free, b - ubar1 = s above it.

- MPC re-solves the deterministic problem at each step: at step 0 its u0 is
  piecewise linear in x0, with a kink where the plan's u1 reaches b.
- T-PFC's u0 is the derivative of that law at the nominal (linear in x0).
- At step 1 both apply the clipped linear law, which is the exact optimum
  of the one-step problem, so they differ only in u0.

The problem is linear-quadratic, so without the bound the two laws are the
same (gap 0): all of the gap comes from the active-set change. The expected
gap is an integral over w0 of closed forms (the cost-to-go after step 1 is
piecewise quadratic; its Gaussian average has a closed form in Phi and phi),
computed by adaptive quadrature split at the kink. It is eps^2 g(s / eps):
exactly eps^2 when s = 0, and for s > 0 super-polynomially small while
eps << s, so the local log-log slope falls from above 4 to 2 as eps grows
through s.

    python bench/tpfc_kink.py
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import quad
from scipy.stats import norm

Q, R, GOAL = 1.0, 1.0, 3.0
U_BAR = Q * GOAL / (R + 2 * Q)  # both nominal controls
LAST_W = 12.0  # w0 beyond 12 standard deviations carries nothing at double precision


def smoothed_tail_cost(y: float, eps: float, bound: float) -> float:
    """E over w1 of min_{u1 <= bound} r u1^2 + q (y + eps w1 + u1 - g)^2."""
    crossing = GOAL - bound * (R + Q) / Q  # below it the bound binds
    sigma = eps
    free = R * Q / (R + Q)  # free cost: free (Y - g)^2
    if sigma == 0.0:
        z = y - GOAL
        return free * z * z if y >= crossing else R * bound ** 2 + Q * (y + bound - GOAL) ** 2
    c = (crossing - y) / sigma
    below, density = norm.cdf(c), norm.pdf(c)

    def part(shift: float) -> tuple[float, float]:
        # E[(Y + shift)^2 1{Y < crossing}] and over Y >= crossing, Y ~ N(y, sigma^2).
        m = y + shift
        low = (m * m + sigma ** 2) * below - sigma * density * (m + crossing + shift)
        return low, m * m + sigma ** 2 - low

    _, above_free = part(-GOAL)
    below_bound, _ = part(bound - GOAL)
    return free * above_free + R * bound ** 2 * below + Q * below_bound


def mpc_first_control(x0: float, bound: float) -> float:
    """The deterministic optimum's u0 from x0 (its plan's u1 on the bound or not)."""
    free = Q * (GOAL - x0) / (R + 2 * Q)
    return free if free <= bound else Q * (GOAL - x0 - bound) / (R + Q)


def tpfc_first_control(x0: float) -> float:
    """The derivative of the optimal law at the nominal (x0 = 0, u1 free)."""
    return U_BAR - Q / (R + 2 * Q) * x0


def expected_gap(eps: float, slack: float) -> float:
    """E[J_T-PFC - J_MPC] at noise eps with the nominal's u1 ``slack`` below its bound."""
    bound = U_BAR + slack

    def gap(w0: float) -> float:
        x0 = eps * w0
        total = 0.0
        for sign, u0 in ((1.0, tpfc_first_control(x0)), (-1.0, mpc_first_control(x0, bound))):
            total += sign * (R * u0 * u0 + smoothed_tail_cost(x0 + u0, eps, bound))
        return total * norm.pdf(w0)

    # Above MPC's kink (its plan's u1 = q (g - x0) / (r + 2q) below the bound)
    # the two laws are the same: only w0 below it contributes.
    kink = -slack * (R + 2 * Q) / Q / eps
    if kink <= -LAST_W:
        return 0.0
    return quad(gap, -LAST_W, kink, epsabs=1e-16, epsrel=1e-10, limit=200)[0]


def main() -> None:
    epsilons = np.array([0.01, 0.02, 0.04, 0.08, 0.16, 0.32])
    print("| slack s of u1 on the nominal | E[J_T-PFC − J_MPC] at ε = "
          + ", ".join(f"{e:g}" for e in epsilons) + " | local slopes | slope over ε 0.01-0.08 |")
    print("|---|---|---|---|")
    for slack in (0.0, 0.003, 0.01, 0.03):
        gaps = np.array([expected_gap(e, slack) for e in epsilons])
        with np.errstate(divide="ignore", invalid="ignore"):
            slopes = np.diff(np.log(gaps)) / np.diff(np.log(epsilons))
        fit = np.polyfit(np.log(epsilons[:4]), np.log(gaps[:4]), 1)[0]
        print(f"| {slack:g} | " + ", ".join(f"{g:.3g}" for g in gaps) + " | "
              + ", ".join(f"{b:.2f}" for b in slopes) + f" | {fit:.2f} |")
    print(f"without the bound (s = 1e9): gap {expected_gap(0.1, 1e9):.1e} at ε 0.1")


if __name__ == "__main__":
    main()
