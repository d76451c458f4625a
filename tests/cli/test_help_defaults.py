"""Every option with a default says it in its help text (``[value]``), in every subcommand."""

from __future__ import annotations

import argparse

from mlnlite.cli import build_parser


def _options(parser: argparse.ArgumentParser, prefix: str):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(sub, f"{prefix} {name}")
        elif action.option_strings and action.dest != "help":
            yield prefix, action


def test_every_default_is_shown_in_the_help() -> None:
    missing = [
        f"{prefix} {action.option_strings[0]} (default {action.default!r})"
        for prefix, action in _options(build_parser(), "mlnlite")
        if action.default not in (None, False, "", argparse.SUPPRESS)
        and "[" not in (action.help or "")
    ]
    assert not missing, "help without its default: " + ", ".join(missing)


def test_the_check_sees_options() -> None:
    assert any(a.option_strings == ["-penalty"] for _, a in _options(build_parser(), "mlnlite"))
