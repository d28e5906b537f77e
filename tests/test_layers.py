"""The package's layers import one way (the import-linter contract in pyproject.toml).

Linted on the assembled package (tests/lint_layers.py, which ``make lint`` runs),
because import-linter cannot follow pyproject's mapping of the top-level
``systems/`` and ``diagrams/`` folders in an editable install.
"""

from __future__ import annotations

from lint_layers import assemble_package, lint


def test_layers_contract_is_kept(tmp_path):
    assemble_package(tmp_path)
    result = lint(tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "1 kept, 0 broken" in result.stdout


def test_an_upward_import_breaks_the_contract(tmp_path):
    package = assemble_package(tmp_path)
    with open(package / "core" / "limits.py", "a") as module:
        module.write("\nimport tlqr_drake.montecarlo.store  # noqa: E402,F401\n")
    result = lint(tmp_path)
    assert result.returncode == 1
    assert "tlqr_drake.core.limits -> tlqr_drake.montecarlo.store" in result.stdout
