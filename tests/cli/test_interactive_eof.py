"""Issue 25 item 10 / issue 26 item 7: sorter-interactive at the end of standard input.

A clean one-line error and exit status 1 (bad input), not an EOFError traceback;
130 stays Ctrl-C's.
"""

from __future__ import annotations

import io

import pytest

from mlnlite.cli import main


@pytest.mark.parametrize("typed", ["", "O1\n", "help\nB2\n"])
def test_sorter_interactive_at_end_of_input_is_a_clean_error(monkeypatch, capsys, typed):
    monkeypatch.setattr("sys.stdin", io.StringIO(typed))
    assert main(["experiment", "run", "sorter-interactive"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and "EOFError" not in err
    assert err.count("error:") == 1
    assert "standard input ended during instructed episode 1 of 2" in err


def test_sorter_interactive_ctrl_c_is_130(monkeypatch, capsys):
    def interrupted(prompt=""):
        raise KeyboardInterrupt

    monkeypatch.setattr("builtins.input", interrupted)
    assert main(["experiment", "run", "sorter-interactive"]) == 130
