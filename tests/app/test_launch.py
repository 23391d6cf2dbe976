"""The `clikqp` entry point: an interrupt while the command line loads is one line, code 130."""

from __future__ import annotations

import builtins

from clikqp.app import launch


def test_an_interrupt_while_loading_the_command_line_is_one_line_and_code_130(
    monkeypatch, capsys
):
    real_import = builtins.__import__

    def interrupted(name, *args, **kwargs):
        if name == "clikqp.app.cli":
            raise KeyboardInterrupt
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", interrupted)
    assert launch.main() == 130
    err = capsys.readouterr().err
    assert err == "clikqp: error: interrupted (SIGINT) while starting\n"


def test_the_entry_point_runs_the_command_line(monkeypatch, capsys):
    monkeypatch.setattr("sys.argv", ["clikqp", "--help"])
    try:
        code = launch.main()
    except SystemExit as exit_:
        code = exit_.code
    assert code == 0
    assert "usage: clikqp" in capsys.readouterr().out
