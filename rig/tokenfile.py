"""A secret token read from a file's first line, so that it stays out of the command line
(what `ps` shows): `rig sim --token-file` and `rig serve --token-file`."""

from __future__ import annotations

from rig.errors import ConfigError


def read_token_file(path: str, flag: str = "--token-file") -> str:
    """The first line of ``path``, stripped. One-line errors naming ``flag`` and the file for
    an unreadable file or an empty first line."""
    try:
        with open(path, encoding="utf-8") as f:
            token = f.readline().strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read the token: {getattr(exc, 'strerror', None) or exc}",
                          where=flag, key=path) from None
    if not token:
        raise ConfigError("its first line is empty: no token", where=flag, key=path)
    return token
