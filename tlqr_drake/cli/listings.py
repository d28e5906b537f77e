"""``tlqr-drake scenarios`` and ``tlqr-drake triggers``: what is shipped, in one line each."""

from __future__ import annotations

import argparse

from tlqr_drake.core.triggers import TRIGGERS


def scenarios_command(args: argparse.Namespace) -> int:
    from tlqr_drake.core.scenario import list_scenarios, load_scenario  # reads YAML with Drake

    for name in list_scenarios():
        s = load_scenario(name)
        print(f"{name:<16} {s.model.name:<13} M={s.num_agents}  T={s.horizon}  "
              f"dt={s.dt:g}  {s.description}")
    return 0


def triggers_command(args: argparse.Namespace) -> int:
    for name, rule in TRIGGERS.items():
        scopes = "team, agent" if rule.agent_form else "team"
        print(f"{name:<12} {rule.summary}\n{'':<12} threshold: {rule.threshold.help}; "
              f"scope: {scopes}")
    return 0


def configure(command: str, parser: argparse.ArgumentParser) -> None:
    """The two listings take no options."""
    if command == "scenarios":
        parser.description = ("List the shipped scenarios: robot, team size M, horizon T, "
                              "time step and description.")
        parser.set_defaults(func=scenarios_command)
    else:
        parser.description = ("List the replan trigger rules, what each one's threshold "
                              "means and the scopes it has.")
        parser.set_defaults(func=triggers_command)
