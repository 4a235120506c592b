"""The ``lasertherm`` command line.

Each sub-command lives in its own module ``lasertherm.cli.<name>`` with a function
``add_parser(subparsers) -> argparse.ArgumentParser`` that registers the command and sets ``func`` (a thin
wrapper that calls a library function and prints its result). Every module of :data:`COMMAND_MODULES` must
import: one that does not is a packaging error and fails loudly (it never silently drops a command). Known
errors (:class:`LaserthermError`) are printed as one line on stderr with exit status 2; warnings
(:class:`LaserthermWarning`) as one ``warning: ...`` line each; anything else keeps its traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import inspect
import os
import shlex
import sys
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, TextIO

from lasertherm import __version__
from lasertherm.cli import interrupts, options
from lasertherm.errors import LaserthermError, LaserthermWarning

interrupts.install_if_command()  # before anything heavy is imported

#: Sub-command modules, in the order ``--help`` lists them.
COMMAND_MODULES: list[str] = [
    "demo",
    "simulate",
    "calibrate_intrinsics",
    "calibrate_extrinsics",
    "solve_pnp",
    "fuse",
    "time_offset",
    "agreement",
    "export_tf",
    "ros1_node",
    "info",
]


def build_parser(only: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser with every command (or only the modules named in ``only``, which keeps the
    start-up of one command from importing the others)."""
    parser = argparse.ArgumentParser(
        prog="lasertherm",
        description="Fuse a 2D laser scanner with a thermal camera: calibrate, fuse, find persons.",
    )
    parser.add_argument("--version", action="version", version=f"lasertherm {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES if only is None else [m for m in COMMAND_MODULES if m in only]:
        importlib.import_module(f"lasertherm.cli.{name}").add_parser(sub)
    options.harden(parser)  # every number finite; --force where a command writes files
    return parser


def _requested_module(argv: Sequence[str]) -> str | None:
    """The command module the first positional argument names (``fuse``, ``calibrate-extrinsics`` ...)."""
    for token in argv:
        if token.startswith("-"):
            return None  # an option before the command (--help, --version): build everything
        name = token.replace("-", "_")
        return name if name in COMMAND_MODULES else None
    return None


def main(argv: Sequence[str] | None = None) -> int:  # noqa: PLR0911 (one exit status per kind of error)
    previous = interrupts.install()
    for stream in (sys.stdout, sys.stderr):  # a non-UTF-8 path printed is escaped, not a traceback
        with contextlib.suppress(AttributeError, ValueError):
            stream.reconfigure(errors="backslashreplace")  # type: ignore[union-attr]
    command = "lasertherm"
    try:
        argv = list(sys.argv[1:] if argv is None else argv)
        module = _requested_module(argv)
        command = f"lasertherm {module.replace('_', '-')}" if module else command
        parser = build_parser(None if module is None else [module])
        if module is not None and module.replace("_", "-") not in _command_names(parser):
            parser = build_parser()
        args = parser.parse_args(argv)
        args.argv = argv  # what the output files record (recorded_command)
        if not getattr(args, "func", None):
            parser.print_help()
            return 1
        command = f"lasertherm {args.command}"
        interrupts.arm()
        options.guard_paths(args)
        with _one_line_warnings():
            rc = args.func(args)
    except LaserthermError as err:
        _error(command, str(err))
        return 2
    except BrokenPipeError:
        with contextlib.suppress(OSError, ValueError):  # the reader (``| head``) went away: stop quietly
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as err:  # every operating-system error is one line with the path and the reason
        from lasertherm.io.files import describe_os_error

        _error(command, describe_os_error(err))
        return 2
    except UnicodeError as err:
        _error(
            command, f"text that is not valid UTF-8 ({type(err).__name__}: {err}); check the file's encoding"
        )
        return 2
    except MemoryError:
        _error(command, "out of memory; the input is larger than this machine can hold")
        return 2
    except KeyboardInterrupt as err:  # SIGINT, and SIGTERM/SIGHUP (lasertherm.cli.interrupts)
        signum = getattr(err, "signum", 2)
        _error(command, "interrupted" if signum == 2 else f"terminated ({interrupts.signal_name(signum)})")
        return 128 + signum
    finally:
        interrupts.restore(previous)
    return int(rc or 0)


def _error(command: str, message: str) -> None:
    with contextlib.suppress(OSError, ValueError):
        line = f"{command}: interrupted" if message == "interrupted" else f"{command}: error: {message}"
        print(line, file=sys.stderr)


def library_defaults(func: Callable[..., Any]) -> dict[str, Any]:
    """The keyword defaults of a library function: what its command's options default to (one source)."""
    return {k: p.default for k, p in inspect.signature(func).parameters.items() if p.default is not p.empty}


def recorded_command(args: argparse.Namespace) -> str:
    """The command line as given (``lasertherm`` + its arguments, shell-quoted), for the output files: run
    from :func:`os.getcwd` (recorded with it by :func:`run_record`), it reproduces the run."""
    argv = getattr(args, "argv", None)
    if argv is None:  # a Namespace not made by main(): the options as parsed
        argv = [str(args.command), *(f"--{k}={v}" for k, v in sorted(resolved_options(args).items()))]
    return shlex.join(["lasertherm", *map(str, argv)])


def resolved_options(args: argparse.Namespace) -> dict[str, Any]:
    """Every option of the run with its value after defaults (JSON/YAML-able: tuples as lists)."""
    out: dict[str, Any] = {}
    for k, v in sorted(vars(args).items()):
        if k in ("func", "argv", "command") or callable(v):
            continue
        out[k] = (
            list(v)
            if isinstance(v, tuple)
            else (v if v is None or isinstance(v, bool | int | float | str) else str(v))
        )
    return out


def run_record(args: argparse.Namespace) -> dict[str, Any]:
    """What an output file records about its run: the command line, the working directory it was run in,
    the lasertherm version and every resolved option (``lasertherm`` reproduces the run from it)."""
    return {
        "command_line": recorded_command(args),
        "working_directory": os.getcwd(),
        "tool_version": f"lasertherm {__version__}",
        "options": resolved_options(args),
    }


@contextmanager
def _one_line_warnings() -> Iterator[None]:
    """Show each :class:`LaserthermWarning` as one ``warning: <message>`` line on stderr (every time)."""
    shown = warnings.showwarning

    def show(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: TextIO | None = None,
        line: str | None = None,
    ) -> None:
        if issubclass(category, LaserthermWarning):
            print(f"warning: {message}", file=sys.stderr)
        else:
            shown(message, category, filename, lineno, file, line)

    with warnings.catch_warnings():
        warnings.simplefilter("always", LaserthermWarning)
        warnings.showwarning = show
        yield


def _command_names(parser: argparse.ArgumentParser) -> set[str]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return set(action.choices)
    return set()


if __name__ == "__main__":
    sys.exit(main())
