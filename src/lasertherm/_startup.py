"""Signals while the ``lasertherm`` command starts (imported first by ``lasertherm/__init__.py``).

When this process is the ``lasertherm`` command (the console script or ``python -m lasertherm.cli.main``),
SIGINT/SIGTERM/SIGHUP are handled from lasertherm's first line on: a signal while the command is still
importing prints one line and exits (status 128 + signal) instead of a traceback.
:mod:`lasertherm.cli.interrupts` takes over in ``main()`` (a signal then stops the run cleanly). In any other
process (a library user, tests) nothing is changed. Only the C module ``_signal`` is imported (``signal``
would import enum first).
"""

import _signal  # type: ignore[import-not-found]
import os as _os
import sys as _sys

__all__ = ["is_command"]


def _starting_up(signum: int, frame: object) -> None:
    try:
        _sys.stderr.write("lasertherm: interrupted while starting\n")
        _sys.stderr.flush()
    finally:
        _os._exit(128 + signum)


def is_command() -> bool:
    """True if this process is the ``lasertherm`` command."""
    name = _os.path.basename(_sys.argv[0]) if getattr(_sys, "argv", None) and _sys.argv[0] else ""
    return name in ("main.py", "-m") or name.startswith("lasertherm")


if is_command():
    for _sig in (_signal.SIGINT, getattr(_signal, "SIGTERM", None), getattr(_signal, "SIGHUP", None)):
        if _sig is not None and _signal.getsignal(_sig) is not _signal.SIG_IGN:
            _signal.signal(_sig, _starting_up)
