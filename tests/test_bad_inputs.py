"""Every kind of bad input in the catalogue: one line naming it, nothing run or written."""

import pytest

from bad_inputs import CATALOGUE
from tlqr_drake.cli import main


def _listing(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize("case", CATALOGUE, ids=[c.kind for c in CATALOGUE])
def test_bad_input_is_refused_in_one_line_before_anything_runs(case, tmp_path, capsys):
    argv = case.argv(tmp_path)
    before = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*") if p.is_file()}
    listing = _listing(tmp_path)
    try:
        status = main(argv)
    except SystemExit as stop:   # argparse
        status = stop.code
    captured = capsys.readouterr()
    err_lines = [line for line in captured.err.splitlines()
                 if not line.startswith("usage:") and not line.startswith("  ")]
    assert status == case.status, captured.err
    assert len(err_lines) == 1, captured.err
    assert case.message in err_lines[0]
    assert captured.out == ""
    assert _listing(tmp_path) == listing                        # nothing created
    assert {p: p.stat().st_mtime_ns for p in before} == before  # nothing rewritten
