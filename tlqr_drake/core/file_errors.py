"""Write errors that name the file: a full disk says which file it stopped.

``write()`` on a full disk raises ``OSError(ENOSPC)`` with no file name (the
file was opened fine); a command's one-line error should still say where.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Iterator


@contextlib.contextmanager
def naming(path: Path | str) -> Iterator[None]:
    """Re-raise an OSError without a file name as one naming ``path``."""
    try:
        yield
    except OSError as error:
        if error.filename is not None:
            raise
        raise OSError(error.errno, error.strerror or str(error), str(path)) from error
