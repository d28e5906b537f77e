"""One-line errors and the exit statuses of every ``tlqr-drake`` command.

A command either succeeds or prints one line, ``tlqr-drake COMMAND: error:
...`` naming the input at fault, and exits with one of these statuses.
Scripts can tell "fix the command" (2) from "rerun it" (3, 4, 130).
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sqlite3
import sys
import tempfile
import threading
from pathlib import Path
from typing import Iterator

#: A file could not be read or written while the command ran.
EXIT_IO = 1
#: The input was refused before anything ran or was written (argparse's too).
EXIT_INPUT = 2
#: The executor was lost (e.g. the Dask scheduler); finished runs are stored.
EXIT_EXECUTOR_LOST = 3
#: Another sweep holds the results folder.
EXIT_BUSY = 4
#: The sweep finished but some of its runs are stored failed or diverged.
EXIT_RUNS_WENT_WRONG = 5
#: Ctrl-C; finished runs are stored.
EXIT_INTERRUPTED = 130


class CommandError(Exception):
    """What a command prints (one line) and the status it exits with."""

    def __init__(self, command: str, message: str, status: int = EXIT_INPUT) -> None:
        super().__init__(message)
        self.command = command
        self.status = status

    def line(self) -> str:
        return f"tlqr-drake {self.command}: error: {' '.join(str(self).split())}"


def run_command(args: argparse.Namespace) -> int:
    """Run ``args.func``; turn the errors a user can meet into one line and a status."""
    command = getattr(args, "command", None) or "tlqr-drake"
    try:
        return args.func(args)
    except CommandError as error:
        print(error.line(), file=sys.stderr)
        return error.status
    except ValueError as error:
        if not _is_store_error(error):
            raise
        # a damaged or edited store met while reading it
        print(f"tlqr-drake {command}: error: {' '.join(str(error).split())}", file=sys.stderr)
        return EXIT_INPUT
    except OSError as error:
        where = f"{error.filename}: " if error.filename else ""
        reason = error.strerror or " ".join(str(error).split())
        print(f"tlqr-drake {command}: error: {where}{reason}", file=sys.stderr)
        return EXIT_IO
    except sqlite3.Error as error:
        print(f"tlqr-drake {command}: error: the results store: "
              f"{' '.join(str(error).split())}", file=sys.stderr)
        return EXIT_IO
    except KeyboardInterrupt:
        print(f"tlqr-drake {command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except ImportError as error:
        if not interrupted_import(error):
            raise
        print(f"tlqr-drake {command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def interrupted_import(error: ImportError) -> bool:
    """True if Ctrl-C stopped the import: a compiled module (pydrake's) that is
    interrupted while it initializes raises ImportError("initialization
    failed") from the KeyboardInterrupt instead of the KeyboardInterrupt."""
    cause, seen = error.__cause__ or error.__context__, set()
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, KeyboardInterrupt):
            return True
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    return False


@contextlib.contextmanager
def noting_interrupts() -> Iterator[list[int]]:
    """Ctrl-C raises KeyboardInterrupt as usual, and is noted in the list yielded.

    An import that Ctrl-C stopped can fail later with another error: numpy
    left half initialized raises AttributeError or RecursionError at its next
    use, without the KeyboardInterrupt in the chain. Whatever fails after a
    noted Ctrl-C is the Ctrl-C's. (Outside the main thread, or in a process
    started with SIGINT ignored, nothing changes.)
    """
    noted: list[int] = []
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is signal.SIG_IGN):   # started to ignore it
        yield noted
        return

    def note(signum, frame):
        noted.append(signum)
        raise KeyboardInterrupt
    previous = signal.signal(signal.SIGINT, note)
    try:
        yield noted
    finally:
        signal.signal(signal.SIGINT, previous)


def _is_store_error(error: BaseException) -> bool:
    """A StoreError, checked without importing the store (and numpy) at start-up."""
    store = sys.modules.get("tlqr_drake.montecarlo.store")
    return store is not None and isinstance(error, store.StoreError)


def check_writable_folder(folder: Path) -> str:
    """Why ``folder`` cannot be (created and) written, or '' if it can.

    Checks the folder, or its nearest existing ancestor, leaving nothing
    behind (an unnamed temporary file): a file in the way, a read-only place.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        return f"{folder} is a file, not a folder"
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        return f"{probe} is a file, not a folder"
    try:
        # A real write is the only test that root, read-only mounts and
        # special file systems (/proc, /sys) all answer truthfully.
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as error:
        return f"{probe} is not writable ({error.strerror or error})"
    return ""
