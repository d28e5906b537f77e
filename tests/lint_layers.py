"""Lint the layers' import contract (pyproject.toml) on the package as installed.

``systems/`` and ``diagrams/`` are top-level folders that pyproject maps into the
package as ``tlqr_drake.systems`` and ``tlqr_drake.diagrams``; import-linter cannot
follow that mapping in an editable install, so this assembles the installed layout
in a temporary folder and runs ``lint-imports`` there. ``make lint`` runs it;
tests/test_layers.py uses the same two functions.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).with_name("lint-imports")


def assemble_package(where: Path) -> Path:
    """Copy tlqr_drake/ with systems/ and diagrams/ inside it, as a wheel installs them."""
    package = where / "tlqr_drake"
    ignore = shutil.ignore_patterns("__pycache__")
    shutil.copytree(ROOT / "tlqr_drake", package, ignore=ignore)
    for folder in ("systems", "diagrams"):
        shutil.copytree(ROOT / folder, package / folder, ignore=ignore)
    return package


def lint(where: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` of the package assembled under ``where``."""
    env = dict(os.environ, PYTHONPATH=str(where))
    return subprocess.run([str(LINT), str(ROOT / "pyproject.toml"), "--no-cache"],
                          cwd=where, env=env, capture_output=True, text=True, timeout=120)


def main() -> int:
    with tempfile.TemporaryDirectory() as folder:
        assemble_package(Path(folder))
        result = lint(Path(folder))
    sys.stdout.write(result.stdout)
    sys.stderr.write(result.stderr)
    return result.returncode


if __name__ == "__main__":
    sys.exit(main())
