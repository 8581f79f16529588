"""Typed, checked reading of one table of a TOML or JSON file.

A :class:`Section` wraps a dict with where it came from (file, object), hands out values
converted and range-checked, remembers which keys were read, and :meth:`Section.finish`
refuses any key nobody asked for (a typo), suggesting the nearest known key.
Every failure is a :class:`rig.errors.ConfigError` naming the file, the object and the key.
"""

from __future__ import annotations

import difflib
import math
import sys
from collections.abc import Iterable
from typing import Any

from rig.errors import ConfigError

_MISSING: Any = object()
#: the largest integer that converts to a float (≈ 1.8e308) and the largest signed 64-bit one
FLOAT_MAX_INT = int(sys.float_info.max)
INT64_MAX = 2**63 - 1


class Section:
    def __init__(self, data: Any, file: str, where: str) -> None:
        if not isinstance(data, dict):
            raise ConfigError(f"must be a table, got {_kind(data)}", file=file, where=where)
        self.data, self.file, self.where = data, file, where
        self._used: set[str] = set()

    # -- errors -------------------------------------------------------------------------
    def error(self, key: str | None, message: str) -> ConfigError:
        return ConfigError(message, file=self.file, where=self.where, key=key)

    def has(self, key: str) -> bool:
        return key in self.data

    def keys(self) -> list[str]:
        return list(self.data)

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        self._used.add(key)
        if key not in self.data:
            if default is _MISSING:
                raise self.missing(key)
            return default
        return self.data[key]

    def missing(self, key: str, message: str = "is required but missing",
                alternatives: Iterable[str] = ()) -> ConfigError:
        """The error for a required ``key`` (or one of its ``alternatives``) that is absent.

        Unknown keys are checked first: a key of the table nobody has read that is a close
        misspelling of the wanted one (``intensty_cd``) is the cause, and is reported as
        the unknown key with its did-you-mean, not as the required key's absence.
        """
        wanted = [key, *alternatives]
        for k in self.data:
            if k in self._used or k in wanted:
                continue
            close = difflib.get_close_matches(k, wanted, n=1)
            if close:
                return self.error(k, f"unknown key (did you mean '{close[0]}'?)")
        return self.error(key, message)

    def finish(self, extra_allowed: Iterable[str] = ()) -> None:
        """Refuse every key that was not read (typos, keys of another version)."""
        known = self._used | set(extra_allowed)
        for key in self.data:
            if key not in known:
                close = difflib.get_close_matches(key, sorted(known), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                raise self.error(key, f"unknown key{hint}")

    # -- scalars ------------------------------------------------------------------------
    def number(self, key: str, default: Any = _MISSING, *, lo: float | None = None,
               hi: float | None = None, lo_open: bool = False, allow_inf: bool = False,
               ) -> float | None:
        v = self.raw(key, default)
        if v is None or (v is default and default is not _MISSING):
            return v
        return self.check_number(key, v, lo=lo, hi=hi, lo_open=lo_open, allow_inf=allow_inf)

    def check_number(self, key: str, v: Any, *, lo: float | None = None,
                     hi: float | None = None, lo_open: bool = False,
                     allow_inf: bool = False, what: str = "") -> float:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.error(key, f"{what}must be a number, got {_kind(v)}")
        if isinstance(v, int) and abs(v) > FLOAT_MAX_INT:
            raise self.error(key, f"{what}must be a number within ±1.8e308, got {_kind(v)}")
        v = float(v)
        if math.isnan(v):
            raise self.error(key, f"{what}must be a number, got NaN")
        if math.isinf(v) and not allow_inf:
            raise self.error(key, f"{what}must be finite, got {v}")
        if lo is not None and (v < lo or (lo_open and v == lo)):
            rel = ">" if lo_open else ">="
            raise self.error(key, f"{what}must be {rel} {_fmt(lo)}, got {_fmt(v)}")
        if hi is not None and v > hi:
            raise self.error(key, f"{what}must be <= {_fmt(hi)}, got {_fmt(v)}")
        return v

    def integer(self, key: str, default: Any = _MISSING, *, lo: int | None = None,
                hi: int | None = None) -> int | None:
        v = self.raw(key, default)
        if v is None or (v is default and default is not _MISSING):
            return v
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(key, f"must be an integer, got {_kind(v)}")
        if lo is not None and v < lo:
            raise self.error(key, f"must be >= {lo}, got {_int(v)}")
        if hi is not None and v > hi:
            raise self.error(key, f"must be <= {hi}, got {_int(v)}")
        if abs(v) > INT64_MAX:
            raise self.error(key, f"must fit in 64 bits (±9.2e18), got {_int(v)}")
        return v

    def string(self, key: str, default: Any = _MISSING, *,
               choices: Iterable[str] | None = None) -> str | None:
        v = self.raw(key, default)
        if v is None or (v is default and default is not _MISSING):
            return v
        if not isinstance(v, str):
            raise self.error(key, f"must be a string, got {_kind(v)}")
        if choices is not None:
            choices = list(choices)
            if v not in choices:
                raise self.error(key, f"must be one of {', '.join(choices)}; got '{v}'")
        return v

    def boolean(self, key: str, default: Any = _MISSING) -> bool | None:
        v = self.raw(key, default)
        if v is None or (v is default and default is not _MISSING):
            return v
        if not isinstance(v, bool):
            raise self.error(key, f"must be true or false, got {_kind(v)}")
        return v

    # -- vectors ------------------------------------------------------------------------
    def vector(self, key: str, default: Any = _MISSING, *, n: int = 3, nonzero: bool = False,
               lo: float | None = None, hi: float | None = None) -> tuple[float, ...] | None:
        v = self.raw(key, default)
        if v is None or (v is default and default is not _MISSING):
            return v
        return self.check_vector(key, v, n=n, nonzero=nonzero, lo=lo, hi=hi)

    def check_vector(self, key: str, v: Any, *, n: int = 3, nonzero: bool = False,
                     lo: float | None = None, hi: float | None = None) -> tuple[float, ...]:
        if not isinstance(v, list | tuple) or len(v) != n:
            raise self.error(key, f"must be a list of {n} numbers, got {_kind(v)}")
        out = tuple(self.check_number(key, x, lo=lo, hi=hi, what=f"element {i} ")
                    for i, x in enumerate(v))
        if nonzero and math.fsum(x * x for x in out) == 0.0:
            raise self.error(key, "must not be a zero-length vector")
        return out

    def number_or_rgb(self, key: str, default: Any = _MISSING, *, lo: float = 0.0,
                      hi: float | None = None) -> tuple[float, float, float] | None:
        """A number (grey) or [r, g, b]; returned as an RGB tuple."""
        v = self.raw(key, default)
        if v is None or (v is default and default is not _MISSING):
            return v
        if isinstance(v, list | tuple):
            return self.check_vector(key, v, n=3, lo=lo, hi=hi)  # type: ignore[return-value]
        x = self.check_number(key, v, lo=lo, hi=hi)
        return (x, x, x)

    # -- nested tables ------------------------------------------------------------------
    def table(self, key: str, default: Any = _MISSING, where: str | None = None,
              ) -> Section | None:
        v = self.raw(key, default)
        if v is None:
            return None
        if not isinstance(v, dict):
            raise self.error(key, f"must be a table, got {_kind(v)}")
        return Section(v, self.file, where or (f"{self.where}: {key}" if self.where else key))

    def tables(self, key: str, label: str) -> list[Section]:
        """An array of tables, each named by its 'name' key when it has one."""
        v = self.raw(key, [])
        if isinstance(v, dict):
            v = [v]
        if not isinstance(v, list):
            raise self.error(key, f"must be an array of tables, got {_kind(v)}")
        out = []
        for i, item in enumerate(v):
            name = item.get("name") if isinstance(item, dict) else None
            where = f"{label} '{name}'" if isinstance(name, str) else f"{label} #{i + 1}"
            out.append(Section(item, self.file, where))
        return out


def _int(v: int) -> str:
    """An integer as an error message shows it: in full up to 20 digits, else its size."""
    if abs(v) < 10**20:
        return str(v)
    digits = int(math.log10(2) * abs(v).bit_length()) + 1  # or one more than it has
    if abs(v) < 10 ** (digits - 1):
        digits -= 1
    return f"an integer of {digits} digits"


def _kind(v: Any) -> str:
    if isinstance(v, bool):
        return f"boolean {str(v).lower()}"
    if isinstance(v, int):
        return f"number {_int(v)}" if abs(v) < 10**20 else _int(v)
    if isinstance(v, float):
        return f"number {_fmt(float(v))}"
    if isinstance(v, str):
        return f"string '{v}'"
    if isinstance(v, list | tuple):
        return f"a list of {len(v)}"
    if isinstance(v, dict):
        return "a table"
    return type(v).__name__


def _fmt(x: float) -> str:
    return f"{x:g}"
