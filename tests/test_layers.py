"""The package's layers import one way (the import-linter contract in pyproject.toml).

``systems/`` and ``diagrams/`` are top-level folders that pyproject maps into
the package, which import-linter cannot follow in an editable install; the
test assembles the installed layout in a temporary folder and lints that.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).with_name("lint-imports")


def _assembled_package(where: Path) -> Path:
    package = where / "tlqr_drake"
    ignore = shutil.ignore_patterns("__pycache__")
    shutil.copytree(ROOT / "tlqr_drake", package, ignore=ignore)
    for folder in ("systems", "diagrams"):
        shutil.copytree(ROOT / folder, package / folder, ignore=ignore)
    return package


def _lint(where: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(where))
    return subprocess.run([str(LINT), str(ROOT / "pyproject.toml"),
                           "--no-cache"], cwd=where, env=env, capture_output=True,
                          text=True, timeout=120)


def test_layers_contract_is_kept(tmp_path):
    _assembled_package(tmp_path)
    result = _lint(tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "1 kept, 0 broken" in result.stdout


def test_an_upward_import_breaks_the_contract(tmp_path):
    package = _assembled_package(tmp_path)
    with open(package / "core" / "limits.py", "a") as module:
        module.write("\nimport tlqr_drake.montecarlo.store  # noqa: E402,F401\n")
    result = _lint(tmp_path)
    assert result.returncode == 1
    assert "tlqr_drake.core.limits -> tlqr_drake.montecarlo.store" in result.stdout
