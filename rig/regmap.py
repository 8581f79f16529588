"""The lamp-node register map (rig/registers.json) as Python objects, and word encoding.

The JSON file is the single source of truth shared with the simulators and the firmware.
Addresses are Modbus protocol addresses (0-based). A register holds a 16-bit word; ``u16``
values are 0..65535 and ``s16`` values −32768..32767 in two's complement.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

#: Modbus limits (Modbus Application Protocol v1.1b3 §6.3, §6.12)
MAX_READ = 125
MAX_WRITE = 123

REGISTERS_JSON = Path(__file__).with_name("registers.json")


@dataclass(frozen=True)
class Register:
    """One register: ``name``, ``address``, ``type`` ("u16"/"s16"), ``unit``, value range."""

    name: str
    address: int
    type: str
    unit: str
    description: str
    default: int = 0
    min: int = 0
    max: int = 65535


@dataclass(frozen=True)
class RegisterMap:
    """The map: holding (read/write, FC03/06/16) and input (read-only, FC04) registers."""

    device_id: int
    version: int
    motors: tuple[str, ...]
    holding: dict[str, Register]
    input: dict[str, Register]
    status_bits: dict[str, int]
    fault_bits: dict[str, int]
    exceptions: dict[str, int]

    @property
    def n_holding(self) -> int:
        return max(r.address for r in self.holding.values()) + 1

    @property
    def n_input(self) -> int:
        return max(r.address for r in self.input.values()) + 1

    def h(self, name: str) -> int:
        """Address of holding register ``name``."""
        return self.holding[name].address

    def i(self, name: str) -> int:
        """Address of input register ``name``."""
        return self.input[name].address

    def holding_at(self, address: int) -> Register:
        return _by_address(self.holding)[address]

    def fault_names(self, bits: int) -> list[str]:
        return [n for n, b in self.fault_bits.items() if bits >> b & 1]

    def status_names(self, bits: int) -> list[str]:
        return [n for n, b in self.status_bits.items() if bits >> b & 1]


def _by_address(table: dict[str, Register]) -> dict[int, Register]:
    return {r.address: r for r in table.values()}


def _register(d: dict, writable: bool) -> Register:
    lo, hi = (-32768, 32767) if d["type"] == "s16" else (0, 65535)
    return Register(name=d["name"], address=int(d["address"]), type=d["type"],
                    unit=d.get("unit", ""), description=d.get("description", ""),
                    default=int(d.get("default", 0)), min=int(d.get("min", lo)) if writable
                    else lo, max=int(d.get("max", hi)) if writable else hi)


@lru_cache(maxsize=4)
def load_regmap(path: str | None = None) -> RegisterMap:
    """Read the register map (default: the packaged rig/registers.json)."""
    data = json.loads(Path(path or REGISTERS_JSON).read_text(encoding="utf-8"))
    holding = {d["name"]: _register(d, True) for d in data["holding"]}
    inputs = {d["name"]: _register(d, False) for d in data["input"]}
    for table in (holding, inputs):
        addrs = sorted(r.address for r in table.values())
        if addrs != list(range(len(addrs))):
            raise ValueError(f"{path or REGISTERS_JSON}: register addresses must be 0..N-1")
    return RegisterMap(device_id=int(data["device_id"]), version=int(data["regmap_version"]),
                       motors=tuple(data["motors"]), holding=holding, input=inputs,
                       status_bits=dict(data["status_bits"]),
                       fault_bits=dict(data["fault_bits"]),
                       exceptions=dict(data["exceptions"]))


def encode(value: int, type_: str) -> int:
    """The 16-bit word [0..65535] that carries integer ``value`` of type "u16" or "s16"."""
    v = int(value)
    if type_ == "u16":
        if not 0 <= v <= 0xFFFF:
            raise ValueError(f"{v} does not fit u16")
        return v
    if type_ == "s16":
        if not -0x8000 <= v <= 0x7FFF:
            raise ValueError(f"{v} does not fit s16")
        return v & 0xFFFF
    raise ValueError(f"unknown register type {type_!r}")


def decode(word: int, type_: str) -> int:
    """The integer a 16-bit ``word`` stands for in type "u16" or "s16"."""
    w = int(word) & 0xFFFF
    if type_ == "s16" and w >= 0x8000:
        return w - 0x10000
    return w


def blocks(values: dict[int, int], max_count: int = MAX_WRITE) -> list[tuple[int, list[int]]]:
    """Group ``{address: word}`` into runs of contiguous addresses, each ≤ ``max_count`` long.

    Each run is one write-multiple (FC16) request: ``[(start, [word, ...]), ...]``.
    """
    out: list[tuple[int, list[int]]] = []
    for a in sorted(values):
        if out and out[-1][0] + len(out[-1][1]) == a and len(out[-1][1]) < max_count:
            out[-1][1].append(values[a])
        else:
            out.append((a, [values[a]]))
    return out


def markdown_tables(rm: RegisterMap | None = None) -> str:
    """The register tables of docs/registers.md, generated from registers.json."""
    rm = rm or load_regmap()
    out = ["### Holding registers (FC03 read, FC06/FC16 write)", "",
           "| address | name | type | unit | default | range | description |",
           "|---:|---|---|---|---:|---|---|"]
    for r in sorted(rm.holding.values(), key=lambda r: r.address):
        out.append(f"| {r.address} | `{r.name}` | {r.type} | {r.unit or '-'} | {r.default} | "
                   f"{r.min}..{r.max} | {r.description} |")
    out += ["", "### Input registers (FC04 read)", "",
            "| address | name | type | unit | description |", "|---:|---|---|---|---|"]
    for r in sorted(rm.input.values(), key=lambda r: r.address):
        out.append(f"| {r.address} | `{r.name}` | {r.type} | {r.unit or '-'} | "
                   f"{r.description} |")
    out += ["", "### Bits", "", "| register | bit | name |", "|---|---:|---|"]
    out += [f"| status | {b} | `{n}` |" for n, b in rm.status_bits.items()]
    out += [f"| faults | {b} | `{n}` |" for n, b in rm.fault_bits.items()]
    return "\n".join(out) + "\n"


if __name__ == "__main__":  # python -m rig.regmap > the tables of docs/registers.md
    print(markdown_tables(), end="")
