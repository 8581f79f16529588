"""Reading a user's file — a config (TOML) or a settings file (JSON) — through one checked path.

Every command that reads a user file (predict, plan, apply, run, render, map, sim) comes here
through :func:`rig.config.load_config` and :func:`rig.settings.load_settings`, so each way a
file can be unreadable is one :class:`rig.errors.ConfigError` naming the file (and, where there
is one, the object and the key), never a traceback:

- not a regular file: a directory, a FIFO (opened without blocking, so a FIFO cannot hang the
  command), a device such as ``/dev/zero`` (which would never end), a socket;
- larger than :data:`MAX_BYTES`, or not UTF-8;
- nested deeper than :data:`MAX_DEPTH` arrays or tables (the parsers recurse once per level:
  100 000 levels of JSON or 5 000 of TOML overflow Python's stack), found by a scan of the
  text before parsing, which names the line, column and key;
- a syntax error, or an integer of more digits than Python converts (4300).

A mesh file is read by trimesh; :func:`regular_file_problem` is its type check.
"""

from __future__ import annotations

import json
import os
import stat
import tomllib
from pathlib import Path
from typing import Any

from rig.errors import ConfigError

#: the largest config or settings file read [bytes]; real ones are a few kB
MAX_BYTES = 16 << 20
#: the deepest nesting of arrays and tables accepted; a real config needs 4
MAX_DEPTH = 64

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def file_kind(mode: int) -> str | None:
    """What a non-regular file is ("a directory", "a FIFO (named pipe)", ...); None for a
    regular file."""
    if stat.S_ISREG(mode):
        return None
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def regular_file_problem(path: str | Path) -> str | None:
    """Why ``path`` cannot be read as a file ("does not exist", "is a directory", ...), or
    None when it is a regular file. Only stat()s the path: never opens a FIFO or a device."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return "does not exist"
    except OSError as exc:
        return f"cannot be read: {exc.strerror or exc}"
    kind = file_kind(st.st_mode)
    return None if kind is None else f"is {kind}, not a file"


def read_text(path: str | Path) -> str:
    """The UTF-8 text of the regular file ``path``; a :class:`ConfigError` naming it else."""
    fname = str(path)
    try:  # O_NONBLOCK: opening a FIFO returns at once instead of waiting for a writer
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
    except FileNotFoundError:
        raise ConfigError("no such file", file=fname) from None
    except OSError as exc:
        raise ConfigError(f"cannot read: {exc.strerror or exc}", file=fname) from None
    try:
        kind = file_kind(os.fstat(fd).st_mode)
        if kind is not None:
            raise ConfigError(f"is {kind}, not a file", file=fname)
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(MAX_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"cannot read: {exc.strerror or exc}", file=fname) from None
    finally:
        os.close(fd)
    if len(data) > MAX_BYTES:
        raise ConfigError(f"is larger than {MAX_BYTES >> 20} MiB: not a config or settings "
                          "file", file=fname)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
                          f"{exc.start})", file=fname) from None


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read and parse the TOML file ``path`` (see the module docstring for what is checked)."""
    return parse_text(read_text(path), str(path), "TOML")


def load_json(path: str | Path) -> Any:
    """Read and parse the JSON file ``path``."""
    return parse_text(read_text(path), str(path), "JSON")


def parse_text(text: str, fname: str, fmt: str) -> Any:
    """Parse ``text`` as ``fmt`` ("TOML" or "JSON") after the nesting scan."""
    deep = deepest(text, toml=fmt == "TOML")
    if deep is not None:
        line, col, key = deep
        raise ConfigError(f"nested more than {MAX_DEPTH} levels deep (line {line}, column "
                          f"{col})", file=fname, key=key or None)
    try:
        data = tomllib.loads(text) if fmt == "TOML" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"not valid {fmt}: {exc}", file=fname) from None
    except RecursionError:  # only if the scan and the parser disagree on a nesting
        raise ConfigError("nested too deeply to read", file=fname) from None
    except ValueError as exc:  # an integer beyond Python's 4300-digit conversion limit
        raise ConfigError(f"not valid {fmt}: {exc}", file=fname) from None
    path = too_deep(data)
    if path is not None:  # TOML dotted keys and table headers nest without brackets
        raise ConfigError(f"nested more than {MAX_DEPTH} levels deep", file=fname, key=path)
    return data


def too_deep(data: Any) -> str | None:
    """The key path (dotted, shortened) to a value nested deeper than :data:`MAX_DEPTH`, or
    None. Iterative, so it cannot overflow the stack itself."""
    stack: list[tuple[Any, int, tuple[str, ...]]] = [(data, 0, ())]
    while stack:
        v, depth, path = stack.pop()
        if depth > MAX_DEPTH:
            return _dotted(path)
        if isinstance(v, dict):
            stack.extend((x, depth + 1, (*path, str(k))) for k, x in v.items())
        elif isinstance(v, list):
            stack.extend((x, depth + 1, path) for x in v)
    return None


def _dotted(path: tuple[str, ...]) -> str:
    return ".".join(path[:4]) + (".…" if len(path) > 4 else "")


def deepest(text: str, toml: bool) -> tuple[int, int, str] | None:
    """(line, column, key) where the nesting of ``[`` and ``{`` first exceeds
    :data:`MAX_DEPTH` in a TOML (``toml``) or JSON text, outside strings and comments; None
    when it never does. The key is the dotted path of keys down to that value (JSON) or the
    table and key of the assignment (TOML)."""
    scan = _Scan(text, toml)
    return scan.run()


class _Scan:
    """One pass over the text, tracking the depth, the line and the keys (see deepest)."""

    def __init__(self, text: str, toml: bool) -> None:
        self.text, self.toml = text, toml
        self.line, self.line_start = 1, 0
        self.keys: list[str | None] = []  # JSON: the key of each open container
        self.pending: str | None = None   # JSON: the key just read, before its value
        self.last: str | None = None      # JSON: the last string literal
        self.table, self.assign = "", ""  # TOML: the table header and the assignment key

    def run(self) -> tuple[int, int, str] | None:
        t, i, n = self.text, 0, len(self.text)
        while i < n:
            c = t[i]
            if c == "\n":
                self.line, self.line_start = self.line + 1, i + 1
            elif c == '"' or (c == "'" and self.toml):
                i = self._string(i)
                continue
            elif c == "#" and self.toml:
                i = t.find("\n", i)
                i = n if i < 0 else i
                continue
            elif c in "[{":
                if self.toml and not self.keys and not t[self.line_start:i].strip():
                    i = self._header(i)
                    continue
                self.keys.append(self.pending)
                self.pending = None
                if len(self.keys) > MAX_DEPTH:
                    return self.line, i - self.line_start + 1, self._key()
            elif c in "]}":
                if self.keys:
                    self.keys.pop()
            elif c == ":" and not self.toml:
                self.pending = self.last
            elif c == "," and not self.toml:
                self.pending = None
            elif c == "=" and self.toml and not self.keys:
                self.assign = t[self.line_start:i].strip().strip("\"'")
            i += 1
        return None

    def _key(self) -> str:
        if self.toml:
            return ".".join(k for k in (self.table, self.assign) if k)
        return _dotted(tuple(k for k in self.keys if k))

    def _header(self, i: int) -> int:
        """A TOML [table] or [[array]] header line: remember its name, skip the line."""
        end = self.text.find("\n", i)
        end = len(self.text) if end < 0 else end
        self.table = self.text[i:end].split("#")[0].strip().strip("[]").strip()
        return end

    def _string(self, i: int) -> int:
        """Skip the string starting at ``i``; the index after it (counting its newlines)."""
        t, q = self.text, self.text[i]
        triple = self.toml and t.startswith(q * 3, i)
        close = q * 3 if triple else q
        j = i + len(close)
        while j < len(t):
            if t[j] == "\\" and q == '"':
                j += 2
                continue
            if t.startswith(close, j):
                break
            if t[j] == "\n" and not triple:
                break  # an unterminated string: the parser reports it
            j += 1
        end = min(j + len(close), len(t))
        if not self.toml:
            self.last = t[i + 1:j]
        newlines = t.count("\n", i, end)
        if newlines:
            self.line += newlines
            self.line_start = t.rfind("\n", i, end) + 1
        return end
