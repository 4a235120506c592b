"""The error hierarchy. Every known failure is a :class:`LaserthermError`.

The CLI prints these as one line on stderr and exits with status 2. Raise them ``from`` the cause, with a
message that tells the user what to do. Something worth telling but not fatal (a damaged bag read as far as
it goes, an implausible temperature) is a :class:`LaserthermWarning` (``warnings.warn``); the CLI prints it
as one ``warning: ...`` line on stderr.
"""

from __future__ import annotations

__all__ = [
    "BagError",
    "CalibrationError",
    "CameraModelError",
    "DetectionError",
    "EncodingError",
    "InputError",
    "LasertermError",
    "LaserthermError",
    "LaserthermWarning",
]


class LaserthermError(Exception):
    """Base class of every error lasertherm raises on purpose."""


#: Deprecated alias (the old, misspelt name); use :class:`LaserthermError`.
LasertermError = LaserthermError


class LaserthermWarning(UserWarning):
    """Something the user should know that does not stop the job (printed by the CLI as one line)."""


class InputError(LaserthermError):
    """A file, argument or message is missing, malformed or inconsistent."""


class BagError(InputError):
    """A bag cannot be opened or read, or lacks a requested topic."""


class CameraModelError(InputError):
    """A camera model or camera YAML is invalid."""


class EncodingError(InputError):
    """An image encoding is unknown or does not carry what is needed (e.g. temperature)."""


class CalibrationError(LaserthermError):
    """A calibration cannot be computed reliably (target not found, degenerate poses, ...)."""


class DetectionError(LaserthermError):
    """A pattern or target could not be detected."""
