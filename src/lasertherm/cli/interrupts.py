"""SIGINT, SIGTERM and SIGHUP for the command line, from its first line.

:func:`install` (called when ``lasertherm.cli.main`` is imported, before anything heavy) sets one handler
for the three signals. While the command starts up (imports, argument parsing) there is nothing to clean
up: the handler prints one line and exits at once (status 128 + signal number). Once :func:`arm` was called
(just before the command runs) the handler raises :class:`Interrupted`, a ``KeyboardInterrupt``, so that
every ``finally`` / ``except BaseException`` of the run removes its staged outputs as for Ctrl-C; a second
signal while that clean-up runs exits at once (the next run removes what is left: lasertherm.io.files).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from types import FrameType
from typing import Any

#: The signals handled (SIGHUP does not exist on Windows).
SIGNALS = tuple(
    s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s
)

_state = {"armed": False, "raised": False}


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal (``signum``)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _handler(signum: int, frame: FrameType | None) -> None:
    if not _state["armed"] or _state["raised"]:
        with contextlib.suppress(Exception):  # stderr closed or broken: exit anyway
            sys.stderr.write(f"lasertherm: interrupted ({signal.Signals(signum).name})\n")
            sys.stderr.flush()
        os._exit(128 + signum)
    _state["raised"] = True
    raise Interrupted(signum)


def install() -> dict[int, Any]:
    """Handle SIGINT/SIGTERM/SIGHUP (a signal that was ignored when we started, e.g. SIGHUP under nohup,
    stays ignored); returns the previous handlers (for :func:`restore`)."""
    previous: dict[int, Any] = {}
    for sig in SIGNALS:
        try:
            old = signal.getsignal(sig)
            if old is signal.SIG_IGN or old is _handler:
                continue
            signal.signal(sig, _handler)
            previous[sig] = old
        except (ValueError, OSError):  # not the main thread (main() called from a thread)
            break
    return previous


def restore(previous: dict[int, Any]) -> None:
    """Put back the handlers :func:`install` replaced (main() called inside another program, e.g. tests)."""
    disarm()
    for sig, old in previous.items():
        with contextlib.suppress(ValueError, OSError, TypeError):
            signal.signal(sig, old)


def install_if_command() -> None:
    """:func:`install` when this process is the ``lasertherm`` command (the console script or
    ``python -m lasertherm.cli.main``), at import time: a signal during the imports is then one line."""
    name = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""
    if name in ("lasertherm", "main.py", "__main__.py", "-m") or name.startswith("lasertherm"):
        install()


def arm() -> None:
    """From now on a signal raises :class:`Interrupted` (the run cleans up) instead of exiting at once."""
    _state["armed"] = True
    _state["raised"] = False


def disarm() -> None:
    _state["armed"] = False


def signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"
