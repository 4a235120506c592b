"""The CLI entry point: help, version, one-line known errors (no data)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from lasertherm.cli.main import build_parser, main


def test_help_lists_commands(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "lasertherm" in out
    assert build_parser().prog == "lasertherm"


def test_version() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "lasertherm.cli.main", "--version"], capture_output=True, text=True, check=True
    )
    assert out.stdout.startswith("lasertherm ")


def test_no_command_prints_help_and_fails(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 1
    assert "usage" in capsys.readouterr().out


def test_one_command_does_not_import_the_others() -> None:
    probe = (
        "import sys\n"
        "try:\n"
        "    from lasertherm.cli.main import main; main(['info', '--help'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "print('lasertherm.sim' in sys.modules, 'lasertherm.fusion.pipeline' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "False False"


def test_unknown_command_still_gives_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["no-such-command"])
    assert exc.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_a_command_module_that_does_not_import_is_an_error(monkeypatch: pytest.MonkeyPatch) -> None:
    """A packaging mistake (a listed command module missing or broken) fails loudly, never just vanishes."""
    from lasertherm.cli import main as cli_main

    monkeypatch.setattr(cli_main, "COMMAND_MODULES", [*cli_main.COMMAND_MODULES, "no_such_command"])
    with pytest.raises(ModuleNotFoundError, match=r"lasertherm\.cli\.no_such_command"):
        cli_main.build_parser()


def test_warnings_are_one_line_each(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A LaserthermWarning a command raises is one ``warning:`` line on stderr, each time it is raised."""
    import argparse
    import warnings

    import lasertherm.cli.info
    from lasertherm.cli.main import main
    from lasertherm.errors import LaserthermWarning

    def fake_run(args: argparse.Namespace) -> int:
        for _ in range(2):
            warnings.warn("bag is damaged; read 80 % of it", LaserthermWarning, stacklevel=1)
        return 0

    monkeypatch.setattr(lasertherm.cli.info, "run", fake_run)
    assert main(["info", "x.bag"]) == 0
    assert capsys.readouterr().err.splitlines() == ["warning: bag is damaged; read 80 % of it"] * 2
