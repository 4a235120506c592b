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
