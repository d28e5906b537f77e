"""Tables, pages and legends name the replan solver and the trigger they were made with."""

import matplotlib.figure
import pytest

from test_figures import fill_store
from tlqr_drake.analysis.report import report_markdown, write_summary
from tlqr_drake.analysis.run_setting import run_setting
from tlqr_drake.core.scenario import with_solvers
from tlqr_drake.montecarlo.store import ResultsStore
from tlqr_drake.plotting.figures import write_figures

TRIGGER = ("trigger `spliced` (threshold 0.02, two-sided, team scope). Conventions: "
           "J = sum_{t<T} c(x_t, u_t) + c_T(x_T); LQR linearized at (xbar_t, ubar_t).")


@pytest.mark.parametrize("solver, line", [
    ("sqp", "Replan solver `sqp` (SQP iterated to its tolerance, warm started from the "
            f"shifted plan); {TRIGGER}"),
    ("sqp:2", f"Replan solver `sqp:2` (at most 2 SQP iterations a replan: approximate MPC); "
              f"{TRIGGER}"),
    ("rti", "Replan solver `rti` (one SQP iteration from the shifted plan (real-time "
            f"iteration): approximate MPC); {TRIGGER}"),
])
def test_summary_table_and_page_name_the_solver_and_trigger(car, tmp_path, solver, line):
    store = tmp_path / "results.sqlite"
    fill_store(store, scenario_text=with_solvers(car, replan=solver).text)
    assert write_summary(store, tmp_path).startswith(line + "\n\n| algorithm |")
    assert (tmp_path / "summary.md").read_text().startswith(line)
    page = report_markdown(store, tmp_path)
    assert f"\n- {line}\n" in page
    assert "- **Partial: 2 runs a cell (fewer than 100)" in page
    with ResultsStore(store, readonly=True) as opened:
        converged = run_setting(opened.latest_manifest()).legend_title() == ""
    assert converged == (solver == "sqp")


def test_figure_legends_name_a_capped_solver(car, tmp_path, monkeypatch):
    store = tmp_path / "results.sqlite"
    fill_store(store, scenario_text=with_solvers(car, replan="sqp:2").text)
    titles = []
    original = matplotlib.figure.Figure.savefig

    def record(figure, *args, **kwargs):
        titles.extend(ax.get_legend().get_title().get_text()
                      for ax in figure.axes if ax.get_legend() is not None)
        return original(figure, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", record)
    write_figures(store, tmp_path / "figs")
    assert len(titles) >= 3 and set(titles) == {"replans: sqp:2"}
