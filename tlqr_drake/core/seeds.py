"""One bound for every seed the package takes.

Drake's ``RandomGenerator`` (the actuator-noise source) takes a 32-bit
unsigned seed, so a run's seed is in [0, MAX_SEED]. A sweep's base seed has
the same bound, so any seed a command prints can be given to any command.
A sweep's run k at noise level eps draws the seed
``montecarlo.grid.run_seed(base seed, eps, k)``, also in [0, MAX_SEED].
"""

from __future__ import annotations

import numbers

#: The largest seed: 2**32 - 1.
MAX_SEED = 2**32 - 1


def check_seed(seed: object, name: str = "seed") -> int:
    """``seed`` as an int; ValueError (naming ``name`` unless it is "") unless it is an
    integer in [0, MAX_SEED]."""
    if (isinstance(seed, bool) or not isinstance(seed, numbers.Integral)
            or not 0 <= seed <= MAX_SEED):
        where = f"{name}: " if name else ""
        raise ValueError(f"{where}must be an integer in [0, {MAX_SEED}], got {seed!r}")
    return int(seed)
