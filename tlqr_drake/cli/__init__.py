"""The tlqr-drake command line."""

import sys

#: Ctrl-C (tlqr_drake.cli.errors.EXIT_INTERRUPTED, not imported here: see main).
_INTERRUPTED = 130


def main(argv: list[str] | None = None) -> int:
    """``tlqr-drake``: the command line, with Ctrl-C during the imports one line too.

    The console script imports only this module; numpy and the command's
    modules load inside the try, so an interrupt while they load is the
    same one line and status as an interrupt while a command runs.
    """
    try:
        from tlqr_drake.cli.main import main as run
    except KeyboardInterrupt:
        print("tlqr-drake: interrupted", file=sys.stderr)
        return _INTERRUPTED
    # Importing the submodule tlqr_drake.cli.main bound the package's name
    # ``main`` to it; ``from tlqr_drake.cli import main`` must stay this function.
    globals()["main"] = _ENTRY
    return run(argv)


_ENTRY = main

__all__ = ["main"]
