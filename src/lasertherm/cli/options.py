"""Shared argument checks of the command line: numbers, and which paths a run reads and writes.

:func:`number` is the one ``type=`` of every number option: it refuses NaN, ±Inf and values out of the
option's range with a one-line argparse error (``argument --window: must be a finite number, got 'nan'``).
:func:`harden` wraps any plain ``type=float``/``type=int`` option of a command that does not use
:func:`number` (so a new option is at least finite) and adds ``--force`` to commands that write files.
:func:`guard_paths` registers the run's inputs (no output may replace one) and checks each output path
before the run starts (docs/bad-input.md, "Files").
"""

from __future__ import annotations

import argparse
import glob
import math
import os
from collections.abc import Callable, Iterator
from typing import Any, NoReturn

#: ``argparse`` dests that name files a command writes.
OUTPUT_FILES = ("output", "json", "plot", "mcap")
#: ``argparse`` dests that name folders a command writes into.
OUTPUT_FOLDERS = ("report", "overlay_dir", "out_dir", "make_package")


def number(
    kind: type = float,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    unit: str = "",
) -> Callable[[str], Any]:
    """An argparse ``type`` for a finite number of ``kind`` (float or int) in ``[low, high]`` (an open end
    with ``low_open`` / ``high_open``; ``None``: unbounded)."""

    def parse(text: str) -> Any:
        try:
            value = kind(text) if kind is float else int(text, 10)
        except (ValueError, TypeError, OverflowError) as err:
            what = "a whole number" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from err
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
        below = low is not None and (value <= low if low_open else value < low)
        above = high is not None and (value >= high if high_open else value > high)
        if below or above:
            raise argparse.ArgumentTypeError(
                f"must be {_range_text(low, high, low_open, high_open, unit)}, got {text}"
            )
        return value

    parse.__name__ = kind.__name__  # argparse names the type in its messages
    parse._lasertherm_number = True  # type: ignore[attr-defined]
    return parse


def _range_text(low: float | None, high: float | None, low_open: bool, high_open: bool, unit: str) -> str:
    u = f" {unit}" if unit else ""
    lo = None if low is None else f"{'>' if low_open else '>='} {low:g}{u}"
    hi = None if high is None else f"{'<' if high_open else '<='} {high:g}{u}"
    return " and ".join(t for t in (lo, hi) if t) or "a finite number"


def number_list(text: str, what: str = "values") -> tuple[float, ...]:
    """Comma-separated finite numbers (``0,1,2.5``); :class:`argparse.ArgumentTypeError` otherwise."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"{what} must be comma-separated numbers, got {text!r}") from err
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{what} must be finite numbers (no nan, inf), got {text!r}")
    return values


def _subparsers(parser: argparse.ArgumentParser) -> Iterator[argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            yield from action.choices.values()


def harden(parser: argparse.ArgumentParser) -> None:
    """Make every plain float/int option of ``parser`` (and its sub-commands) refuse NaN/Inf, and give every
    command that writes files a ``--force`` option (replace read-only outputs and outputs with several hard
    links)."""
    for p in [parser, *_subparsers(parser)]:
        p.error = _one_line_error(p)  # type: ignore[method-assign,assignment]
        dests = {a.dest for a in p._actions}
        for action in p._actions:
            if action.type is float or action.type is int:
                action.type = number(action.type)
        if dests & set(OUTPUT_FILES + OUTPUT_FOLDERS) and "force" not in dests:
            p.add_argument(
                "--force",
                action="store_true",
                help="replace an output that is read-only or has several hard links",
            )


def _one_line_error(p: argparse.ArgumentParser) -> Callable[[str], NoReturn]:
    """``parser.error`` that prints one line (the message and where to find the usage), exit status 2."""

    def error(message: str) -> NoReturn:
        p.exit(2, f"{p.prog}: error: {message} (see {p.prog} --help)\n")

    return error


def _values(args: argparse.Namespace, skip: tuple[str, ...]) -> Iterator[str]:
    for dest, value in vars(args).items():
        if dest in skip or dest in ("func", "argv"):  # argv: the raw command line (main records it)
            continue
        for v in value if isinstance(value, list | tuple) else [value]:
            if isinstance(v, str) and v:
                yield v


def input_paths(args: argparse.Namespace) -> list[str]:
    """Every string argument that names an existing file or folder (globs expanded), outputs excepted."""
    found: list[str] = []
    for v in _values(args, OUTPUT_FILES + OUTPUT_FOLDERS):
        if glob.has_magic(v):
            found.extend(glob.glob(v)[:100_000])
        else:
            try:
                if os.path.lexists(v):
                    found.append(v)
            except (OSError, ValueError):
                continue
    return found


def guard_paths(args: argparse.Namespace) -> None:
    """Register the run's inputs and check every output before the run starts (raises
    :class:`lasertherm.errors.InputError` with one line)."""
    from lasertherm.io import files

    files.set_force(bool(getattr(args, "force", False)))
    files.clear_inputs()
    files.register_inputs(input_paths(args))
    for dest in OUTPUT_FILES:
        path = getattr(args, dest, None)
        if isinstance(path, str) and path:
            files.check_output(path)
    for dest in OUTPUT_FOLDERS:
        path = getattr(args, dest, None)
        if isinstance(path, str) and path:
            files.check_folder_is_not_input(path)
