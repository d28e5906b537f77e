"""One command-line vocabulary: every command describes itself, shows its defaults, starts light."""

import subprocess
import sys
from argparse import SUPPRESS

import pytest

from tlqr_drake.cli.main import COMMANDS, build_parser
from tlqr_drake.cli.options import threshold_help
from tlqr_drake.core.triggers import TRIGGERS


def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return action.choices


@pytest.mark.parametrize("command", list(COMMANDS))
def test_every_command_has_a_description_and_its_help_shows_each_default(command):
    sub = _subparsers()[command]
    text = " ".join(sub.format_help().split())
    assert sub.description and " ".join(sub.description.split()) in text
    shown = [a for a in sub._actions if a.option_strings and not (
        a.default is None or a.default is False or a.default == [] or a.default == SUPPRESS)]
    for action in shown:
        assert f"(default: {action.default})" in text, (command, action.dest)
    if command == "simulate":
        assert {a.dest for a in shown} >= {"scenario", "algorithm", "epsilon", "seed"}
        assert "--epsilon EPSILON noise level (default: 0.4)" in text


def test_threshold_help_is_the_registry_s_each_meaning_once():
    text = threshold_help()
    for name, rule in TRIGGERS.items():
        assert name in text and rule.threshold.help.replace("%", "%%") in text
    assert text.count("a relative cost deviation") == 1


def _loaded_after(argv):
    """Which of Drake, scipy, pandas, matplotlib a fresh process has loaded after ``argv``."""
    probe = ("import sys\n"
             "from tlqr_drake.cli.main import main\n"
             "try:\n"
             f"    main({argv!r})\n"
             "except SystemExit:\n"
             "    pass\n"
             "print(sorted(m for m in ('pydrake', 'scipy', 'pandas', 'matplotlib') "
             "if m in sys.modules))\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=120, check=True)
    return done.stdout.strip().splitlines()[-1]


def test_help_and_the_trigger_list_start_without_drake():
    assert _loaded_after(["--help"]) == "[]"
    assert _loaded_after(["triggers"]) == "[]"
    # scenarios reads YAML with Drake's typed loader, and nothing heavier
    assert _loaded_after(["scenarios"]) == "['pydrake']"


def test_every_public_name_loads_on_first_use_from_the_module_that_defines_it():
    import tlqr_drake as td
    from tlqr_drake.core.triggers import TRIGGERS as REGISTRY

    assert td.TRIGGERS is REGISTRY
    for name in td.__all__:
        assert getattr(td, name) is not None and name in dir(td)
    with pytest.raises(AttributeError, match="no attribute 'nonesuch'"):
        td.nonesuch
