"""`--backend`: which bus each lamp and sensor of the patch is driven on.

Each ``--backend`` value (repeatable; `rig apply`, `rig run`, `rig serve`, `rig calibrate
--measure`) is one of:

- ``URL`` — replaces every patched bus of a kind the URL can carry (``modbus-rtu:``,
  ``modbus-tcp:`` replace the Modbus buses, ``dmx:``, ``sacn:``, ``artnet:`` the DMX ones,
  ``sim`` every bus); the last such value wins;
- ``BUS=URL`` — replaces one bus of the patch: ``BUS`` is that bus's URL as the config
  writes it (``modbus-rtu:/dev/ttyUSB0?baud=115200``), or that URL without its ``?``
  options (``modbus-rtu:/dev/ttyUSB0``); ``URL`` must carry what the bus carries. It wins
  over the plain ``URL`` values whatever the order (so ``--backend sim --backend
  dmx:/dev/ttyUSB1=dmx:/dev/pts/4`` simulates every bus but that DMX line); the last for
  the same bus wins. A ``BUS`` that names no bus of the patch is refused in one line that
  lists the patch's buses (:func:`check_backends`);
- ``config`` — the patch's own buses (the commands drop every value then).

Telling the two forms apart needs no patch: a value is a plain URL when it parses as one
and no ``=`` sits in its port or option values (a plain URL's ``=`` are its options'); else
it is ``BUS=URL`` split at the first ``=`` whose both sides parse as bus URLs.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from rig.devices import BusUrl, parse_url
from rig.errors import ConfigError

#: --backend's help, the same in apply, run, serve and calibrate
BACKEND_HELP = ("bus URL overriding the patch's buses of its kind, or BUS=URL overriding one "
                "bus of the patch (BUS: its URL as the config writes it, or without the "
                "?options); repeatable; 'config' uses the patch's own buses")


KIND_NAMES = {"modbus": "Modbus", "dmx": "DMX"}


def _url(text: str) -> BusUrl | None:
    try:
        return parse_url(text)
    except ValueError:
        return None


def parse_backend(text: str) -> tuple[str | None, BusUrl]:
    """``(BUS, URL)`` of a ``--backend`` value: BUS None for a plain URL (every bus of its
    kinds). A value that is neither form is a ConfigError naming --backend and the value."""
    u = _url(text)
    if u is not None and "=" not in u.target and not any(
            "=" in str(v) for v in u.options.values()):
        return None, u
    tail = None  # after the first BUS= that is a bus URL: what is wrong with it is said
    for i in (k for k, ch in enumerate(text) if ch == "="):
        if _url(text[:i]) is None:
            continue
        url = _url(text[i + 1:])
        if url is not None:
            return text[:i], url
        tail = text[i + 1:] if tail is None else tail
    text_url = text if tail is None else tail
    try:
        parse_url(text_url)
    except ValueError as exc:
        raise ConfigError(f"{exc} (a bus URL, or BUS=URL for one bus of the patch)",
                          where="--backend", key=text) from None
    raise ConfigError("must be a bus URL, or BUS=URL for one bus of the patch",
                      where="--backend", key=text)


def names_bus(name: str, bus: str) -> bool:
    """Whether ``name`` (the BUS of ``BUS=URL``) names the patch bus ``bus``: its URL, or
    its URL without the ``?`` options."""
    return name in (bus, bus.split("?", 1)[0])


def bus_url(bus: str, kind: str, backends: Iterable[str]) -> str:
    """The URL a patch bus ``bus`` carrying ``kind`` ("modbus" or "dmx") is driven on under
    ``backends`` (the --backend values): a ``BUS=URL`` naming it, else the last plain URL
    that carries ``kind``, else ``bus`` itself."""
    url, own = bus, None
    for b in backends:
        name, u = parse_backend(b)
        if name is None:
            if kind in u.kinds():
                url = u.text
        elif names_bus(name, bus):
            if kind not in u.kinds():
                raise ConfigError(f"bus '{bus}' carries {KIND_NAMES[kind]}, '{u.text}' "
                                  "cannot",
                                  where="--backend", key=b)
            own = u.text
    return own or url


def patch_buses(patch: Any) -> dict[str, str]:
    """Every bus of a patch (lamps' and sensors') → what it carries ("modbus" or "dmx")."""
    out = {lp.bus: lp.kind for lp in patch.lamps.values()}
    out.update({s.bus: "modbus" for s in getattr(patch, "sensors", ()) or ()})
    return out


def check_backends(backends: Iterable[str], patch: Any) -> None:
    """Refuse, before anything is opened, a ``BUS=URL`` whose BUS names no bus of
    ``patch`` (one line listing the buses) or whose URL cannot carry that bus's traffic."""
    buses = patch_buses(patch) if patch is not None else {}
    for b in backends:
        name, _ = parse_backend(b)
        if name is None:
            continue
        hit = [bus for bus in buses if names_bus(name, bus)]
        if not hit:
            listed = ", ".join(buses) or "none: the config has no [rig] patch"
            raise ConfigError(f"'{name}' names no bus of the patch (its buses: {listed})",
                              where="--backend", key=b)
        for bus in hit:
            bus_url(bus, buses[bus], [b])


__all__ = ["BACKEND_HELP", "bus_url", "check_backends", "names_bus", "parse_backend", "patch_buses"]
