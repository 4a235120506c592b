"""The error hierarchy. Every known failure is a :class:`LasertermError`.

The CLI prints these as one line on stderr and exits with status 2. Raise them ``from`` the cause, with a
message that tells the user what to do.
"""

from __future__ import annotations


class LasertermError(Exception):
    """Base class of every error lasertherm raises on purpose."""


class InputError(LasertermError):
    """A file, argument or message is missing, malformed or inconsistent."""


class BagError(InputError):
    """A bag cannot be opened or read, or lacks a requested topic."""


class CameraModelError(InputError):
    """A camera model or camera YAML is invalid."""


class EncodingError(InputError):
    """An image encoding is unknown or does not carry what is needed (e.g. temperature)."""


class CalibrationError(LasertermError):
    """A calibration cannot be computed reliably (target not found, degenerate poses, ...)."""


class DetectionError(LasertermError):
    """A pattern or target could not be detected."""
