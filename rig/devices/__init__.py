"""Device backends, python-can style: a bus is opened from a URL and its class is found by the
URL's scheme in :data:`BACKENDS` and imported only when used.

    modbus-rtu:/dev/ttyUSB0?baud=115200[&timeout=0.2]   Modbus RTU over a serial port
    modbus-tcp:127.0.0.1:5020[?timeout=0.5]              Modbus TCP
    dmx:/dev/ttyUSB1[?refresh=1.0]                        DMX512 via an Enttec DMX USB Pro
    sim[?speed=1]                                         the in-process simulated rig
    sacn:127.0.0.1[:5568]?universe=1&priority=100         sACN (E1.31) unicast; "multicast"
    artnet:127.0.0.1[:6454]?universe=0[&sync=1]           Art-Net 4 ArtDmx (15-bit address)
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import TYPE_CHECKING
from urllib.parse import parse_qsl

from rig.errors import ConfigError

if TYPE_CHECKING:
    from rig.devices.base import Bus

#: scheme → "module:class"; each class takes (BusUrl) and is a rig.devices.base bus
BACKENDS: dict[str, dict[str, str]] = {
    "modbus-rtu": {"modbus": "rig.devices.modbus:ModbusRtuBus"},
    "modbus-tcp": {"modbus": "rig.devices.modbus:ModbusTcpBus"},
    "dmx": {"dmx": "rig.devices.dmx:EnttecDmxBus"},
    "sim": {"modbus": "rig.devices.sim:SimModbusBus", "dmx": "rig.devices.sim:SimDmxBus"},
    "sacn": {"dmx": "rig.devices.netdmx:SacnBus"},
    "artnet": {"dmx": "rig.devices.netdmx:ArtnetBus"},
}

#: query options each scheme accepts, with their types
OPTIONS: dict[str, dict[str, type]] = {
    "modbus-rtu": {"baud": int, "timeout": float},
    "modbus-tcp": {"timeout": float},
    "dmx": {"refresh": float},
    "sim": {"speed": float},
    "sacn": {"universe": int, "priority": int, "preview": int, "name": str, "rate": float,
             "keepalive": float, "discovery": float, "iface": str, "ttl": int},
    "artnet": {"universe": int, "sync": int, "rate": float, "keepalive": float},
}
#: integer options of the network DMX buses, with their ranges (0 allowed where it means
#: something: Art-Net Port-Address 0, sACN priority 0, switches off)
RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "sacn": {"universe": (1, 63999), "priority": (0, 200), "preview": (0, 1),
             "rate": (0, 44), "keepalive": (0, 60), "discovery": (0, 3600), "ttl": (0, 255)},
    "artnet": {"universe": (0, 32767), "sync": (0, 1), "rate": (0, 44), "keepalive": (0, 60)},
}


@dataclass(frozen=True)
class BusUrl:
    """A parsed bus URL: ``scheme``, ``target`` (port path or host:port), ``options``."""

    text: str
    scheme: str
    target: str
    options: dict[str, float | int | str] = field(default_factory=dict)

    def kinds(self) -> tuple[str, ...]:
        """What this bus can carry: "modbus", "dmx" or both (sim)."""
        return tuple(BACKENDS[self.scheme])

    @property
    def host_port(self) -> tuple[str, int]:
        host, _, port = self.target.rpartition(":")
        return host, int(port)


def parse_url(text: str) -> BusUrl:
    """Parse and check a bus URL; a bad one raises ValueError with the reason."""
    if not isinstance(text, str) or not text:
        raise ValueError("must be a bus URL such as 'modbus-rtu:/dev/ttyUSB0?baud=115200'")
    scheme, _, rest = text.partition(":")
    if text == "sim" or text.startswith(("sim?", "sim:")):
        scheme, rest = "sim", text[3:].lstrip(":")
    if scheme not in BACKENDS:
        raise ValueError(f"unknown backend '{scheme}' (known: {', '.join(BACKENDS)})")
    target, _, query = rest.partition("?")
    if scheme == "sim" and rest.startswith("?"):
        target, query = "", rest[1:]
    opts: dict[str, float | int | str] = {}
    for k, v in parse_qsl(query, keep_blank_values=True):
        typ = OPTIONS[scheme].get(k)
        if typ is None:
            raise ValueError(f"unknown option '{k}' for {scheme} "
                             f"(known: {', '.join(OPTIONS[scheme]) or 'none'})")
        try:
            opts[k] = typ(v)
        except ValueError:
            kind = {int: "an integer", float: "a number"}.get(typ, f"a {typ.__name__}")
            raise ValueError(f"option '{k}' must be {kind}, got '{v}'") from None
        rng = RANGES.get(scheme, {}).get(k)
        if rng is not None and not rng[0] <= opts[k] <= rng[1]:
            raise ValueError(f"option '{k}' must be in {rng[0]:g}..{rng[1]:g}, got '{v}'")
        if typ is not str and opts[k] <= 0 and (rng is None or k in ("rate", "keepalive")):
            raise ValueError(f"option '{k}' must be > 0, got '{v}'")
    if scheme in ("modbus-rtu", "dmx") and not target:
        raise ValueError(f"{scheme} needs a serial port, e.g. '{scheme}:/dev/ttyUSB0'")
    if scheme == "modbus-tcp":
        host, _, port = target.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ValueError("modbus-tcp needs host:port, e.g. 'modbus-tcp:127.0.0.1:5020'")
    if scheme in ("sacn", "artnet"):
        _check_net_target(scheme, target)
    return BusUrl(text=text, scheme=scheme, target=target, options=opts)


def _check_net_target(scheme: str, target: str) -> None:
    host, sep, port = target.rpartition(":")
    if not sep:
        host, port = target, ""
    if not host or (sep and (not port.isdigit() or not 0 < int(port) < 65536)):
        raise ValueError(f"{scheme} needs a host[:port]"
                         + (" or 'multicast'" if scheme == "sacn" else "")
                         + f", e.g. '{scheme}:127.0.0.1?universe=1'")


def bus_class(url: BusUrl, kind: str) -> type:
    """The bus class for ``url`` carrying ``kind`` ("modbus" or "dmx"), imported lazily."""
    target = BACKENDS[url.scheme].get(kind)
    if target is None:
        raise ConfigError(f"bus '{url.text}' cannot carry {kind}")
    modname, cls = target.split(":")
    return getattr(importlib.import_module(modname), cls)


def open_bus(url: str | BusUrl, kind: str, **kwargs: object) -> Bus:
    """Open the bus at ``url`` for ``kind`` traffic ("modbus" → RegisterBus, "dmx" → DmxBus)."""
    u = parse_url(url) if isinstance(url, str) else url
    return bus_class(u, kind)(u, **kwargs)
