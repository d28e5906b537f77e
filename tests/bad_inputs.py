"""The catalogue of bad inputs: each is refused before anything runs or is written.

One entry a kind: the command line (built in a scratch folder), the exit
status, and a fragment of the one-line message. test_bad_inputs.py runs
every entry; bench/fault_table.py prints the table of docs/reliability.md
from the same entries.
"""

from __future__ import annotations

import sqlite3
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from tlqr_drake.core.scenario import load_scenario

CAR = load_scenario("car")
SWEEP = ["sweep", "--algorithms", "tlqr", "--runs", "1", "--epsilons", "0.2",
         "--workers", "0", "--no-figures", "--no-progress"]


@dataclass(frozen=True)
class BadInput:
    """One kind of bad input.

    Attributes:
        kind: what is wrong, for the table.
        argv: the command line, given the scratch folder.
        status: the exit status expected.
        message: a fragment of the one line expected on stderr.
    """

    kind: str
    argv: Callable[[Path], list[str]]
    status: int
    message: str


def _car(folder: Path, old: str, new: str, name: str = "edited") -> str:
    assert old in CAR.text, old
    path = folder / f"{name}.yaml"
    path.write_text(CAR.text.replace(old, new))
    return str(path)


def _line_of(start: str) -> int:
    """1-based line of the car file that begins with ``start``."""
    return next(i for i, line in enumerate(CAR.text.splitlines(), 1) if line.startswith(start))


def _text(folder: Path, text: str, name: str = "edited") -> str:
    path = folder / f"{name}.yaml"
    path.write_text(text)
    return str(path)


def _sweep(folder: Path, *extra: str, scenario: str = "car") -> list[str]:
    return [*SWEEP, "--scenario", scenario, "--out", str(folder / "out"), *extra]


def _alias_bomb(folder: Path) -> str:
    """lqr.Q as 10000 aliases of one 10000-entry row: 80 KB of text, 10^8 values."""
    row = "[" + ", ".join(["1"] * 10_000) + "]"
    rows = "[" + ", ".join(["*r"] * 10_000) + "]"
    return _text(folder, CAR.text.replace("  Q: [10, 10, 100, 100]", f"  Q: {rows}").replace(
        "lqr:\n", f"lqr:\n  R0: &r {row}\n"))


def _many_agents(folder: Path) -> str:
    agents = "".join(f"  - start: [{i}.0, 0.0, 0.0, 0.0]\n    goal: [{i}.0, 9.0, 0.0, 0.0]\n"
                     for i in range(65))
    start = CAR.text.index("agents:\n")
    end = CAR.text.index("control_lower")
    return _text(folder, CAR.text[:start] + "agents:\n" + agents + CAR.text[end:])


def _store(folder: Path, corrupt: bool = False) -> Path:
    """A real store of one car run (corrupted on request)."""
    from tlqr_drake.montecarlo.executors import InlineExecutor
    from tlqr_drake.montecarlo.sweep import SweepRequest, run_sweep

    path = folder / "out" / "results.sqlite"
    run_sweep(CAR, SweepRequest(["tlqr"], [0.2], 1), path, InlineExecutor(), progress=False)
    if corrupt:
        data = bytearray(path.read_bytes())
        data[100:4096] = b"\xff" * (4096 - 100)
        path.write_bytes(bytes(data))
    return path


def _foreign_store(folder: Path) -> Path:
    path = folder / "out" / "results.sqlite"
    path.parent.mkdir()
    with sqlite3.connect(path) as db:
        db.execute("CREATE TABLE runs (x)")
    db.close()
    return path


def _file(folder: Path, name: str, text: str = "x") -> str:
    path = folder / name
    path.write_text(text)
    return str(path)


CATALOGUE: tuple[BadInput, ...] = (
    # sizes (item 6)
    BadInput("epsilon range finer than the key resolution",
             lambda d: _sweep(d, "--epsilons", "0:1:1e-9"), 2,
             "step 1e-09 is finer than the grid's resolution 1e-06"),
    BadInput("epsilon range with too many values",
             lambda d: _sweep(d, "--epsilons", "0:10000:0.0001"), 2,
             "--epsilons: 100000001 values exceeds the limit 10000"),
    BadInput("grid with too many runs",
             lambda d: _sweep(d, "--runs", "100000000000"), 2,
             "= 100000000000 runs exceeds the limit 1000000 (raise it with --limit runs=N)"),
    BadInput("horizon too long", lambda d: _sweep(d, scenario=_car(
        d, "horizon: 35", "horizon: 1000000")), 2,
        "horizon: 1000000 steps exceeds the limit 10000"),
    BadInput("YAML aliases expanding to a huge matrix",
             lambda d: _sweep(d, scenario=_alias_bomb(d)), 2,
             "YAML values exceeds the limit 100000"),  # the count follows car.yaml
    BadInput("too many agents", lambda d: _sweep(d, scenario=_many_agents(d)), 2,
             "agents: 65 agents exceeds the limit 64"),
    BadInput("H_c study value too long",
             lambda d: _sweep(d, "--algorithms", "mpc-sh", "--control-horizons", "99999999"),
             2, "--control-horizons/--horizons: 99999999 exceeds the limit 10000"),
    BadInput("horizon just under the limit (MPC-like memory, T^2 / 2 plan steps)",
             lambda d: _sweep(d, "--algorithms", "tlqr2", scenario=_car(
                 d, "horizon: 35", "horizon: 9999")), 2,
             "horizon: T = 9999 steps: a run of tlqr2 builds programs of 49995000 plan steps "
             "in all, about 69,512,772 MB, above the memory limit"),
    BadInput("simulate a horizon just under the limit", lambda d: [
        "simulate", "--scenario", _car(d, "horizon: 35", "horizon: 9999"), "--algorithm",
        "mpc"], 2, "a run of mpc builds programs of 49995000 plan steps in all"),
    BadInput("animate a horizon just under the limit", lambda d: [
        "animate", "--scenario", _car(d, "horizon: 35", "horizon: 9999"), "--algorithm", "mpc",
        "--out", str(d / "a.html")], 2, "a run of mpc builds programs of 49995000 plan steps"),
    BadInput("unknown --limit", lambda d: _sweep(d, "--limit", "memory=3"), 2,
             "unknown limit 'memory'"),
    # integer overflow (item 7)
    BadInput("seed beyond the one seed bound",
             lambda d: _sweep(d, "--seed", "99999999999999999999999999"), 2,
             "argument --seed: must be an integer in [0, 4294967295], got 9999999999"),
    BadInput("epsilon too large for the store key",
             lambda d: _sweep(d, "--epsilons", "0.4,1e13"), 2,
             "--epsilons: 1e+13 is above the maximum 1e+09"),
    BadInput("threshold too large for the store key",
             lambda d: _sweep(d, "--algorithms", "tlqr2", "--thresholds", "1e13"), 2,
             "--thresholds: 1e+13 is above the maximum 1e+09"),
    # one-line errors (item 8)
    BadInput("YAML syntax error", lambda d: _sweep(d, scenario=_car(
        d, "agents:", "agents: [")), 2, "YAML error at line"),
    BadInput("tab in YAML", lambda d: _sweep(d, scenario=_car(
        d, "  wheelbase", "\twheelbase")), 2, "found character '\\t' that cannot start"),
    BadInput("!!python/object tag", lambda d: _sweep(d, scenario=_car(
        d, "description:", "x: !!python/object:os.system ls\ndescription:")), 2,
        f"YAML tag !!python/object:os.system at line {_line_of('description:')} is not allowed"),
    BadInput("negative scheduler timeout",
             lambda d: _sweep(d, "--scheduler", "tcp://127.0.0.1:9",
                              "--scheduler-timeout", "-1"), 2,
             "--scheduler-timeout: must be > 0 seconds and finite (got -1)"),
    BadInput("NaN scheduler timeout",
             lambda d: _sweep(d, "--scheduler", "tcp://127.0.0.1:9",
                              "--scheduler-timeout", "nan"), 2,
             "--scheduler-timeout: must be > 0 seconds and finite (got nan)"),
    BadInput("scheduler address without a port",
             lambda d: _sweep(d, "--scheduler", "notaurl"), 2,
             "--scheduler notaurl: not a scheduler address; expected tcp://HOST:PORT"),
    BadInput("--out below a file",
             lambda d: [*SWEEP, "--scenario", "car", "--out", _file(d, "afile") + "/sub"], 2,
             "afile is a file, not a folder"),
    BadInput("--out in a place that cannot be written",
             lambda d: [*SWEEP, "--scenario", "car", "--out", "/proc/tlqr-out"], 2,
             "--out /proc/tlqr-out: /proc is not writable"),
    BadInput("simulate --plot in a missing folder",
             lambda d: ["simulate", "--plot", str(d / "missing" / "p.png")], 2,
             "does not exist"),
    BadInput("simulate --plot neither a folder nor a figure file",
             lambda d: ["simulate", "--plot", str(d / "figure")], 2,
             "neither an existing folder nor a file ending in .png, .pdf, .svg"),
    BadInput("simulate --plot in a place that cannot be written",
             lambda d: ["simulate", "--plot", "/proc/p.png"], 2, "/proc is not writable"),
    # scenario checks (item 9)
    BadInput("start == goal", lambda d: _sweep(d, scenario=_car(
        d, "goal: [3.5, 7.0, 1.5707963267948966, 0.0]", "goal: [3.0, 1.0, 0.0, 0.0]")), 2,
        "every agent starts at its goal"),
    BadInput("unknown solver option", lambda d: _sweep(d, scenario=_text(
        d, CAR.text + "solvers:\n  replan:\n    solver: snopt\n"
                      "    options: {Nosuch option: 3}\n")), 2,
        "solvers.replan.options: snopt refuses them: Error setting Snopt integer parameter"),
    BadInput("missing dt", lambda d: _sweep(d, scenario=_car(d, "dt: 0.1\n", "")), 2,
             "dt: missing"),
    BadInput(".inf in a weight", lambda d: _sweep(d, scenario=_car(
        d, "Q: [10, 10, 100, 100]", "Q: [10, .inf, 100, 100]")), 2,
        "lqr.Q: entries must be finite"),
    BadInput(".nan in a weight", lambda d: _sweep(d, scenario=_car(
        d, "control_weight: [20, 200]", "control_weight: [20, .nan]")), 2,
        "cost.control_weight: entries must be finite"),
    BadInput("empty scenario file", lambda d: _sweep(d, scenario=_text(d, "")), 2,
             "the file is empty"),
    BadInput("corrupted store", lambda d: [
        "report", str(_store(d, corrupt=True).parent)], 2, "is corrupted or unreadable"),
    # stores and exports (items 2, 5, 10, 14)
    BadInput("another program's SQLite file as the store", lambda d: _sweep(
        d) if _foreign_store(d) else [], 2, "not a tlqr-drake results store (no meta table)"),
    BadInput("another base seed into a store", lambda d: _sweep(
        d, "--seed", "4") if _store(d) else [], 2, "holds runs of --seed 0, not --seed 4"),
    BadInput("another scenario into a store", lambda d: _sweep(d, scenario=_car(
        d, "horizon: 35", "horizon: 30")) if _store(d) else [], 2,
        "holds runs of scenario 'car'"),
    BadInput("export --csv onto the store", lambda d: [
        "export", str(_store(d).parent), "--csv", str(d / "out" / "results.sqlite")], 2,
        "is a results store (or one of its files)"),
    BadInput("export --csv onto the store's -wal", lambda d: [
        "export", str(_store(d).parent), "--csv", str(d / "out" / "results.sqlite-wal")], 2,
        "is a results store (or one of its files)"),
    BadInput("export into a place that cannot be written", lambda d: [
        "export", str(_store(d).parent), "--csv", "/proc/runs.csv"], 2,
        "--csv /proc/runs.csv: /proc is not writable"),
    BadInput("export over a file that is not an export", lambda d: [
        "export", str(_store(d).parent), "--csv", _file(d, "notes.csv", "my notes\n")], 2,
        "exists and was not written by tlqr-drake; remove it or pass --force"),
    # the command-line vocabulary (cli/options.py): each type, each command alike
    BadInput("negative noise level", lambda d: ["simulate", "--epsilon", "-1"], 2,
             "tlqr-drake simulate: error: argument --epsilon: must be a finite number >= 0 "
             "(got -1)"),
    BadInput("infinite noise level", lambda d: ["animate", "--epsilon", "inf", "--out",
                                                str(d / "a.html")], 2,
             "tlqr-drake animate: error: argument --epsilon: must be a finite number >= 0 "
             "(got inf)"),
    BadInput("seed one past the bound", lambda d: ["simulate", "--seed", "4294967296"], 2,
             "tlqr-drake simulate: error: argument --seed: must be an integer in "
             "[0, 4294967295], got 4294967296"),
    BadInput("seed that is not an integer", lambda d: ["predict", "--seed", "1.5"], 2,
             "tlqr-drake predict: error: argument --seed: '1.5' is not an integer"),
    BadInput("negative stored run index", lambda d: ["animate", str(d), "--run", "-1"], 2,
             "tlqr-drake animate: error: argument --run: must be >= 0 (got -1)"),
    BadInput("zero runs to draw", lambda d: ["predict", "--runs", "0"], 2,
             "tlqr-drake predict: error: argument --runs: must be >= 1 (got 0)"),
    BadInput("negative worker count", lambda d: _sweep(d, "--workers", "-1"), 2,
             "tlqr-drake sweep: error: argument --workers: must be >= 0 (got -1)"),
    BadInput("unknown algorithm", lambda d: ["simulate", "--algorithm", "lqg"], 2,
             "tlqr-drake simulate: error: argument --algorithm: algorithm: unknown 'lqg'"),
    BadInput("repeated algorithm", lambda d: ["animate", "--algorithms", "tlqr,tlqr",
                                              "--out", str(d / "a.html")], 2,
             "tlqr-drake animate: error: argument --algorithms: repeated algorithm in "
             "'tlqr,tlqr'"),
    BadInput("empty algorithm list", lambda d: _sweep(d, "--algorithms", ""), 2,
             "tlqr-drake sweep: error: argument --algorithms: give one or more algorithm "
             "names, comma-separated"),
    BadInput("unknown trigger rule", lambda d: ["simulate", "--trigger", "often"], 2,
             "tlqr-drake simulate: error: argument --trigger: trigger.rule: unknown 'often'"),
    BadInput("repeated trigger rule", lambda d: _sweep(d, "--triggers", "spliced,spliced"), 2,
             "tlqr-drake sweep: error: argument --triggers: repeated trigger in "
             "'spliced,spliced'"),
    BadInput("threshold that is not a number", lambda d: ["simulate", "--threshold", "2%"], 2,
             "tlqr-drake simulate: error: argument --threshold: '2%' is not a number"),
    BadInput("threshold outside its rule's range",
             lambda d: ["simulate", "--trigger", "mahalanobis", "--threshold", "1"], 2,
             "tlqr-drake simulate: error: trigger.threshold: rule 'mahalanobis' takes a "
             "chi-square level in (0, 1), e.g. 0.99, got 1.0"),
    BadInput("negative threshold in a study",
             lambda d: _sweep(d, "--algorithms", "tlqr2", "--thresholds", "0.02,-0.1"), 2,
             "trigger.threshold: rule 'spliced' takes a relative cost deviation >= 0, e.g. "
             "0.02 (2%), got -0.1"),
    BadInput("negative noise level in a list", lambda d: ["predict", "--epsilons", "0.1,-0.2"],
             2, "tlqr-drake predict: error: argument --epsilons: -0.2 is below the minimum 0"),
    BadInput("unknown --limit of simulate", lambda d: ["simulate", "--limit", "memory=3"], 2,
             "tlqr-drake simulate: error: argument --limit: unknown limit 'memory'"),
    BadInput("non-positive scheduler timeout",
             lambda d: _sweep(d, "--scheduler", "tcp://127.0.0.1:9",
                              "--scheduler-timeout", "0"), 2,
             "tlqr-drake sweep: error: argument --scheduler-timeout: must be > 0 seconds and "
             "finite (got 0)"),
    BadInput("predict --plot neither a folder nor a figure file",
             lambda d: ["predict", "--plot", str(d / "tubes")], 2,
             "tlqr-drake predict: error: --plot"),
    # issue 19: outputs, stores, YAML shapes, small items
    BadInput("animate --out onto the store", lambda d: [
        "animate", str(_store(d).parent), "--epsilon", "0.2", "--run", "0", "--out",
        str(d / "out" / "results.sqlite")], 2, "is a results store (or one of its files)"),
    BadInput("animate --out with a figure suffix", lambda d: [
        "animate", "--out", str(d / "x.png")], 2,
        "expected a file ending in .html, .htm (got '.png')"),
    BadInput("animate --gif with a page suffix", lambda d: [
        "animate", "--gif", str(d / "x.html")], 2, "expected a file ending in .gif"),
    BadInput("animate without --out or --gif", lambda d: ["animate"], 2,
             "give --out FILE.html and/or --gif FILE.gif"),
    BadInput("report --markdown over a file tlqr-drake did not write", lambda d: [
        "report", str(_store(d).parent), "--markdown", _file(d, "page.md", "mine\n")], 2,
        "page.md: exists and was not written by tlqr-drake; remove it or pass --force"),
    BadInput("report --markdown into a place that cannot be written", lambda d: [
        "report", str(_store(d).parent), "--markdown", "/proc/page.md"], 2,
        "--markdown /proc/page.md: /proc is not writable"),
    BadInput("a solvers section that is not a mapping", lambda d: _sweep(
        d, scenario=_text(d, CAR.text + "solvers: {replan: 7}\n")), 2,
        "solvers.replan: expected a mapping (solver, options), got '7'"),
    BadInput("a key given twice", lambda d: _sweep(d, scenario=_car(
        d, "dt: 0.1\n", "dt: 0.1\ndt: 0.2\n")), 2, "duplicate key 'dt' at line"),
    BadInput("a word where dt's number goes", lambda d: _sweep(d, scenario=_car(
        d, "dt: 0.1", "dt: fast")), 2, "dt: expected a number, got 'fast'"),
    BadInput("an epsilon below the key resolution", lambda d: _sweep(d, "--epsilons", "1e-7"),
             2, "--epsilons: 1e-07 is finer than the grid's resolution 1e-06"),
    BadInput("an empty --out", lambda d: [*SWEEP, "--scenario", "car", "--out", ""], 2,
             "argument --out: an empty folder name"),
    BadInput("a scheduler address of an unsupported scheme", lambda d: _sweep(
        d, "--scheduler", "inproc://x"), 2, "--scheduler inproc://x: scheme 'inproc' is not "
                                             "supported"),
    # study axes (--vary): each value checked by the scenario's validation, the field named
    BadInput("--vary an unknown field", lambda d: _sweep(d, "--vary", "lqr.W=1"), 2,
             "--vary: lqr.W: not a scenario field"),
    BadInput("--vary a matrix that is not positive definite", lambda d: _sweep(
        d, "--vary", "lqr.R=[1000,10000];[0,1]"), 2,
        "--vary: lqr.R: must be positive definite, smallest eigenvalue 0"),
    BadInput("--vary a word where a number goes", lambda d: _sweep(d, "--vary", "dt=fast"), 2,
             "--vary: dt: expected a number, got 'fast'"),
    BadInput("--vary a list entry that is not there", lambda d: _sweep(
        d, "--vary", "agents[3].goal=[1,2,0,0]"), 2,
        "--vary: agents[3].goal: agents has 1 entries (index 0..0)"),
    BadInput("--vary list values separated by commas", lambda d: _sweep(
        d, "--vary", "lqr.R=[1,2],[3,4]"), 2,
        "argument --vary: lqr.R: '[1,2],[3,4]' is not a JSON list"),
    BadInput("--vary and its short form on one field", lambda d: _sweep(
        d, "--vary", "trigger.threshold=0.1", "--thresholds", "0.2"), 2,
        "trigger.threshold is also given with --vary"),
    # chained runs (conventions.nominal_reuse): a sweep's runs are independent
    BadInput("chained runs swept", lambda d: _sweep(d, scenario=_text(
        d, CAR.text + "conventions:\n  nominal_reuse: reference_code\n")), 2,
        "conventions.nominal_reuse: 'reference_code' chains runs"),
    BadInput("chained runs on a sweep axis", lambda d: _sweep(
        d, "--vary", "conventions.nominal_reuse=paper,reference_code"), 2,
        "--vary: conventions.nominal_reuse: 'reference_code' chains runs"),
    BadInput("one chained T-LQR2 run simulated alone", lambda d: [
        "simulate", "--scenario", _text(d, CAR.text + "conventions:\n  nominal_reuse: "
                                          "reference_code\n"), "--algorithm", "tlqr2"], 2,
        "conventions.nominal_reuse: 'reference_code' starts each T-LQR2 run from the plan"),
)
