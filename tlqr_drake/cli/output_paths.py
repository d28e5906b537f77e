"""The one overwrite rule for every file a ``tlqr-drake`` command writes.

Checked before any work, each refusal one line with exit status 2:

- never a results store or one of its companions (``results.sqlite``,
  ``-wal``, ``-shm``, ``-journal``, ``.lock``, or any SQLite file), even with
  ``--force``: a store lost to a typo is a sweep lost;
- the suffix the writer produces (HTML into ``x.png`` is refused);
- a folder that exists (or can be made) and can be written;
- never an existing file this package did not write, unless ``--force``.

How the package knows it wrote a file: after writing, a command records the
file's name and sha256 in ``.tlqr-drake-outputs.json`` in the file's folder.
A file counts as ours only while its bytes are still the recorded ones, so a
figure someone edited, or a file copied in from elsewhere, needs ``--force``.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

from tlqr_drake.cli.errors import CommandError, check_writable_folder

#: The record of what this package wrote in a folder (a dotfile beside the files).
RECORD_NAME = ".tlqr-drake-outputs.json"
#: Files that belong to a results store (names, in any folder).
STORE_SUFFIXES = ("", "-wal", "-shm", "-journal", ".lock")
SQLITE_HEADER = b"SQLite format 3\x00"


def is_store_file(path: Path, store_name: str = "results.sqlite") -> bool:
    """Whether ``path`` is a results store, one of its companions, or any SQLite file."""
    path = Path(path)
    if path.name in {store_name + suffix for suffix in STORE_SUFFIXES}:
        return True
    if path.name.endswith(("-wal", "-shm", "-journal")):
        return True
    try:
        with path.open("rb") as handle:
            return handle.read(len(SQLITE_HEADER)) == SQLITE_HEADER
    except OSError:
        return False


def _digest(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _record(folder: Path) -> dict[str, str]:
    try:
        data = json.loads((folder / RECORD_NAME).read_text())
    except (OSError, ValueError):
        return {}
    files = data.get("files") if isinstance(data, dict) else None
    return {str(k): str(v) for k, v in files.items()} if isinstance(files, dict) else {}


def written_here(path: Path) -> bool:
    """Whether this package wrote ``path`` and nobody changed it since."""
    path = Path(path)
    recorded = _record(path.parent).get(path.name)
    try:
        return recorded is not None and recorded == _digest(path)
    except OSError:
        return False


def record_written(paths: Iterable[Path]) -> None:
    """Remember that this package wrote ``paths`` (their current bytes)."""
    by_folder: dict[Path, list[Path]] = {}
    for path in paths:
        by_folder.setdefault(Path(path).parent, []).append(Path(path))
    for folder, files in by_folder.items():
        record = _record(folder)
        record.update({p.name: _digest(p) for p in files if p.is_file()})
        temporary = folder / f"{RECORD_NAME}.{os.getpid()}.tmp"
        temporary.write_text(json.dumps({"files": record}, indent=1, sort_keys=True))
        os.replace(temporary, folder / RECORD_NAME)


def target_problem(path: Path, suffixes: Sequence[str], *, force: bool = False,
                   folder_must_exist: bool = False) -> str:
    """Why ``path`` must not be written ('' if it may); reads only.

    Args:
        path: the file a command is about to write.
        suffixes: what its name may end in (lower case, with the dot).
        force: overwrite an existing file this package did not write.
        folder_must_exist: refuse a missing folder instead of creating it.
    """
    path = Path(path)
    if not str(path) or str(path) in (".", "./") or path.name == "":
        return "an empty path or the current folder; give a file name"
    if is_store_file(path):
        return "is a results store (or one of its files); choose another file"
    if path.is_dir():
        return "is a folder, give a file name"
    if path.suffix.lower() not in suffixes:
        return (f"expected a file ending in {', '.join(suffixes)}"
                f" (got {path.suffix or 'no suffix'!r})")
    if folder_must_exist and not path.parent.is_dir():
        return f"folder {path.parent} does not exist"
    problem = check_writable_folder(path.parent)
    if problem:
        return problem
    if path.exists() and not force and not written_here(path):
        return "exists and was not written by tlqr-drake; remove it or pass --force"
    return ""


def check_target(command: str, option: str, path: Path | None, suffixes: Sequence[str], *,
                 force: bool = False, folder_must_exist: bool = False) -> Path | None:
    """``path`` if it may be written; else CommandError (status 2) naming ``option``."""
    if path is None:
        return None
    problem = target_problem(path, suffixes, force=force, folder_must_exist=folder_must_exist)
    if problem:
        raise CommandError(command, f"{option} {path}: {problem}")
    return Path(path)


def check_folder_targets(command: str, option: str, folder: Path, names: Iterable[str], *,
                         force: bool = False) -> None:
    """Every file ``names`` a command may write into ``folder``, checked as one target each."""
    problem = check_writable_folder(folder)
    if problem:
        raise CommandError(command, f"{option} {folder}: {problem}")
    for name in names:
        path = Path(folder) / name
        if path.exists() and (is_store_file(path) or path.is_dir()
                              or not (force or written_here(path))):
            reason = ("is a folder" if path.is_dir() and not is_store_file(path)
                      else "exists and was not written by tlqr-drake; remove it or pass "
                           "--force")
            raise CommandError(command, f"{option}: {path} {reason}")
