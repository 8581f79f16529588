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
