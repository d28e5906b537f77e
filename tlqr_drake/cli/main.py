"""The ``tlqr-drake`` command line: its commands and the module of each.

A command's module is imported only when that command is run (or its
``--help`` asked for), so ``tlqr-drake --help``, ``scenarios`` and
``triggers`` start without loading Drake, pandas or matplotlib. Each module
has ``configure(command, parser)``, which adds the command's options and its
function (``parser.set_defaults(func=...)``).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from tlqr_drake.cli.errors import (EXIT_INTERRUPTED, interrupted_import, noting_interrupts,
                                   run_command)

#: command -> (module that configures and runs it, one-line summary)
COMMANDS: dict[str, tuple[str, str]] = {
    "simulate": ("tlqr_drake.cli.simulate", "run one closed loop and print its metrics"),
    "sweep": ("tlqr_drake.cli.sweep",
              "Monte Carlo sweep over scenario variant x algorithm x epsilon x run"),
    "plot": ("tlqr_drake.cli.sweep", "write the figures of a results folder"),
    "report": ("tlqr_drake.cli.sweep",
               "one Markdown page with the summary table, claims and figures"),
    "check-store": ("tlqr_drake.cli.sweep",
                    "check a results store for damage (SQLite's integrity check)"),
    "export": ("tlqr_drake.cli.sweep", "one row a run as CSV / Parquet"),
    "migrate": ("tlqr_drake.cli.sweep",
                "bring a results folder of an older store schema to this version's"),
    "animate": ("tlqr_drake.cli.animate",
                "a Meshcat page (HTML) or GIF of one run, simulated or stored"),
    "predict": ("tlqr_drake.cli.predict",
                "predicted mean and std of J/Jbar and the state covariances of a tracking "
                "policy, from the linearized closed loop"),
    "check": ("tlqr_drake.cli.check",
              "check a scenario's robot model: every scalar type, Jacobians, the nominal"),
    "scenarios": ("tlqr_drake.cli.listings", "list the shipped scenarios"),
    "triggers": ("tlqr_drake.cli.listings", "list the replan trigger rules"),
}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; every command's options, or with ``command`` only that one's.

    Args:
        command: the command whose module is loaded ("" for none, None for all).
    """
    from tlqr_drake.cli.options import Parser   # numpy: imported where Ctrl-C is noted
    parser = Parser(prog="tlqr-drake",
                    description="Decoupled feedback (T-LQR, T-LQR2, MT-LQR) against MPC "
                                "under actuator noise, on Drake.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, summary) in COMMANDS.items():
        sub = commands.add_parser(name, help=summary, description=summary)
        if command is None or command == name:
            importlib.import_module(module).configure(name, sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    named = next((word for word in argv if not word.startswith("-")), "")
    sweeps = named == "sweep" and not {"-h", "--help"} & set(argv)
    try:
        with noting_interrupts() as interrupted:
            try:
                if sweeps:
                    # The local pool's fork server imports Drake beside this process's
                    # own imports; a sweep that does not use it (other executors, bad
                    # input, nothing left to run) stops it.
                    from tlqr_drake.montecarlo.executors import start_server
                    start_server()
                parser = build_parser(named if named in COMMANDS else "")
            except BaseException as error:  # Ctrl-C while Drake and the command import
                if not (interrupted or isinstance(error, KeyboardInterrupt)
                        or isinstance(error, ImportError) and interrupted_import(error)):
                    raise
                print(f"tlqr-drake {named or 'tlqr-drake'}: interrupted", file=sys.stderr)
                return EXIT_INTERRUPTED
        return run_command(parser.parse_args(argv))
    finally:
        executors = sys.modules.get("tlqr_drake.montecarlo.executors")
        if sweeps and hasattr(executors, "stop_waiting_server"):
            executors.stop_waiting_server()


if __name__ == "__main__":
    sys.exit(main())
