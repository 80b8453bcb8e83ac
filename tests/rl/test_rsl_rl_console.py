"""rsl-rl's per-iteration console block stays off inside a Prefect task whose ``log_prints`` replaces ``print`` (quadgen.rl.runner)."""

from __future__ import annotations

from unittest import mock

import rsl_rl.utils.logger as rsl_rl_logger

from quadgen.rl.runner import rsl_rl_console


def _print_as_rsl_rl_does(text: str) -> None:
    # rsl-rl's Logger.log calls print(log_string) from its own module: the name resolves there first
    exec("print(text)", vars(rsl_rl_logger), {"text": text})


def test_the_block_is_dropped_unless_the_rsl_rl_console_is_asked_for():
    seen: list[str] = []
    # what Prefect's log_prints does: builtins.print replaced for the task (prefect.logging.loggers.patch_print)
    with mock.patch("builtins.print", lambda *args, **kwargs: seen.append(" ".join(map(str, args)))):
        with rsl_rl_console("progress"):
            _print_as_rsl_rl_does("Learning iteration 1/10")
            print("[rl] it 1/10")  # quadgen's own progress line, printed outside rsl-rl's module, still goes out
        with rsl_rl_console("rsl_rl"):
            _print_as_rsl_rl_does("Learning iteration 2/10")
        _print_as_rsl_rl_does("after")  # the patch does not outlive the context
    assert seen == ["[rl] it 1/10", "Learning iteration 2/10", "after"]
    assert "print" not in vars(rsl_rl_logger)
