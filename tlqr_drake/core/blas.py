"""One BLAS thread for the planner's small matrices.

The condensed QP multiplies and factors matrices of tens to a few hundred
rows. OpenBLAS splits even those across threads, and on a machine whose cores
are busy (a sweep runs one worker per core) the threads wait for each other:
a 70-control subproblem took 47 ms with the default threads against 1.6 ms
with one. numpy and scipy each bundle an OpenBLAS; both are set.
"""

from __future__ import annotations

import ctypes
import os
from functools import lru_cache
from pathlib import Path

import numpy
import scipy

#: The thread-count setters the bundled OpenBLAS builds export.
_SETTERS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
            "openblas_set_num_threads64_", "openblas_set_num_threads")


@lru_cache(maxsize=1)
def use_one_blas_thread() -> int:
    """Set numpy's and scipy's OpenBLAS to one thread; returns how many were set.

    Processes started from this one inherit OPENBLAS_NUM_THREADS=1.
    """
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    count = 0
    for package in (numpy, scipy):
        folder = Path(package.__file__).parent.parent / f"{package.__name__}.libs"
        for library in folder.glob("*openblas*.so*"):
            handle = ctypes.CDLL(str(library))
            for name in _SETTERS:
                setter = getattr(handle, name, None)
                if setter is not None:
                    setter(1)
                    count += 1
                    break
    return count
