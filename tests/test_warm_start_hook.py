"""The fork server's excepthook: silent only for a worker whose pool is gone as it starts."""

import multiprocessing.spawn as spawn
import sys

from tlqr_drake.montecarlo import warm_start


def _raise_in_spawn_main(error):
    """An exception whose traceback passes through a function named _main in spawn.py."""
    namespace = {}
    exec(compile("def _main(error):\n    raise error\n", spawn.__file__, "exec"), namespace)
    try:
        namespace["_main"](error)
    except Exception:  # noqa: BLE001
        return sys.exc_info()


def test_an_orphan_worker_start_is_silent_and_other_errors_are_printed(capsys):
    warm_start._quiet_orphan_workers(*_raise_in_spawn_main(FileNotFoundError(2, "gone")))
    assert capsys.readouterr().err == ""
    warm_start._quiet_orphan_workers(*_raise_in_spawn_main(ValueError("a real bug")))
    err = capsys.readouterr().err
    assert "ValueError: a real bug" in err and "Traceback" in err
    try:
        raise FileNotFoundError(2, "elsewhere")   # not while a worker starts: printed
    except FileNotFoundError:
        warm_start._quiet_orphan_workers(*sys.exc_info())
    assert "FileNotFoundError" in capsys.readouterr().err
