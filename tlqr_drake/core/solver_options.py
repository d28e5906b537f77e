"""Solver options checked at load time, and solver console output kept quiet.

Drake checks option names and types only inside ``Solve``, so a misspelt
option would fail every run of a sweep the same way; one solve of a
one-variable problem with the options finds out when the scenario loads.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from functools import lru_cache
from pathlib import Path
from typing import Iterator

import pydrake
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions

SOLVER_CLASSES = {"ipopt": IpoptSolver, "snopt": SnoptSolver}


@lru_cache(maxsize=32)
def solver_option_problem(solver: str, options: tuple) -> str:
    """Why ``solver`` refuses ``options`` (sorted (key, value) pairs); '' if it takes them."""
    if not options:
        return ""
    instance = SOLVER_CLASSES[solver]()
    if not instance.available():
        return ""  # the planner reports an unavailable solver when it is used
    settings = SolverOptions()
    for key, value in options:
        settings.SetOption(instance.solver_id(), key, value)
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(1)
    prog.AddQuadraticCost([[2.0]], [0.0], x)
    try:
        with stdout_silenced():
            instance.Solve(prog, None, settings)
    except RuntimeError as error:
        return f"{solver} refuses them: {' '.join(str(error).split())}"
    return ""


@contextlib.contextmanager
def stdout_silenced() -> Iterator[None]:
    """Send file descriptor 1 to /dev/null (solvers write there from C and Fortran)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
        yield
    finally:
        for flush in _FLUSHES:  # buffered output would reach the terminal later
            flush(None)
        os.dup2(saved, 1)
        os.close(saved)


def _output_flushes() -> list:
    """C stdio's fflush, and gfortran's flush of every unit (SNOPT is Fortran)."""
    flushes = [ctypes.CDLL(None).fflush]
    for library in (Path(pydrake.__file__).parents[1] / "drake.libs").glob("libgfortran*"):
        flushes.append(ctypes.CDLL(str(library))._gfortran_flush_i4)
    return flushes


_FLUSHES = _output_flushes()
