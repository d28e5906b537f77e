"""The package's layers import one way (the import-linter contract in pyproject.toml).

``make lint`` runs the same command on the working tree; here the tree is
copied so that one test can add an upward import and see the contract break.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).with_name("lint-imports")


def _copied_package(where: Path) -> Path:
    package = where / "tlqr_drake"
    shutil.copytree(ROOT / "tlqr_drake", package, ignore=shutil.ignore_patterns("__pycache__"))
    return package


def _lint(where: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` of the package found first on PYTHONPATH (``where``)."""
    env = dict(os.environ, PYTHONPATH=str(where))
    return subprocess.run([str(LINT), str(ROOT / "pyproject.toml"), "--no-cache"],
                          cwd=where, env=env, capture_output=True, text=True, timeout=120)


def test_layers_contract_is_kept():
    result = _lint(ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "1 kept, 0 broken" in result.stdout


def test_an_upward_import_breaks_the_contract(tmp_path):
    package = _copied_package(tmp_path)
    with open(package / "core" / "limits.py", "a") as module:
        module.write("\nimport tlqr_drake.montecarlo.store  # noqa: E402,F401\n")
    result = _lint(tmp_path)
    assert result.returncode == 1
    assert "tlqr_drake.core.limits -> tlqr_drake.montecarlo.store" in result.stdout
