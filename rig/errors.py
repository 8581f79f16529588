"""The exception tree of the controller.

Every error the command line reports without a traceback derives from :class:`RigError`.
Classes also inherit the standard exception they stand for (ValueError, TimeoutError, ...),
so callers that know only the standard library can still catch them.
"""

from __future__ import annotations


class RigError(Exception):
    """Base class of every error the `rig` command reports as a one-line message."""


class ConfigError(RigError, ValueError):
    """Invalid input: a config, settings or brief file, or a command-line value.

    The message names the file, the object (lamp, target, ...) and the key.
    """

    def __init__(self, message: str, *, file: str | None = None, where: str | None = None,
                 key: str | None = None) -> None:
        self.file, self.where, self.key, self.reason = file, where, key, message
        parts = [p for p in (file, where, f"key '{key}'" if key else None) if p]
        super().__init__(": ".join([*parts, message]))


class DeviceError(RigError, OSError):
    """A device did not do what it was asked (no answer, a protocol error, a refusal)."""

    def __init__(self, message: str, *, device: str | None = None) -> None:
        self.device = device
        super().__init__(f"device '{device}': {message}" if device else message)


class DeviceTimeout(DeviceError, TimeoutError):
    """A device did not answer in time, or motion/fade did not finish in time."""


class LimitError(ConfigError):
    """A setting lies outside what a device can do; nothing was sent."""


class DeviceRefused(DeviceError):
    """A device answered with a Modbus exception (``code``: 1 function, 2 address, 3 value,
    4 device failure, 6 busy)."""

    def __init__(self, message: str, *, device: str | None = None, code: int = 0) -> None:
        self.code = code
        super().__init__(message, device=device)


class BusError(DeviceError, ConnectionError):
    """A bus could not be opened or its connection was lost."""


class ApplyError(DeviceError):
    """Applying a cue failed on some lamps; ``result`` (rig.apply.ApplyResult) says which,
    what they failed to do, and the state every lamp was left in."""

    def __init__(self, message: str, *, result: object = None) -> None:
        self.result = result
        super().__init__(message)


class ConfigWarning(UserWarning):
    """A config is usable but something in it was dropped (e.g. a mesh's degenerate faces);
    the message names the file, the object and what was dropped."""
