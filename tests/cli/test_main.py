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
