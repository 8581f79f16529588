"""Art-Net 4 framing: ArtDmx, ArtSync, ArtPoll and ArtPollReply (UDP port 6454).

Every packet starts with "Art-Net\\0" and a little-endian OpCode; then the protocol version
14, high byte first. ArtDmx (0x5000): sequence (1..255, 0 = off), physical port, SubUni (the
low byte of the 15-bit Port-Address), Net (its high 7 bits), data length (big-endian, even,
2..512), data. ArtSync (0x5200): two zero bytes; a node that has seen it holds each ArtDmx
until the next ArtSync, so several universes change together. ArtPoll (0x2000): flags,
diagnostics priority; every node answers ArtPollReply (0x2100) with its IP, name and the
Port-Addresses of its ports (Net, Sub-Net switches and the low nibble of each port).

Reference: Artistic Licence, "Art-Net 4 Specification" (rev. 1.4), sections ArtDmx, ArtSync,
ArtPoll and ArtPollReply.
"""

from __future__ import annotations

import socket
from dataclasses import dataclass, replace

PORT = 6454
ID = b"Art-Net\x00"
OP_POLL, OP_POLL_REPLY, OP_DMX, OP_SYNC = 0x2000, 0x2100, 0x5000, 0x5200
PROTOCOL = 14
PORT_ADDRESSES = (0, 32767)
POLL_REPLY_LEN = 239


def _head(op: int) -> bytes:
    return ID + op.to_bytes(2, "little")


def art_dmx(port_address: int, sequence: int, data: bytes, physical: int = 0) -> bytes:
    """An ArtDmx packet to the 15-bit ``port_address`` (the data is padded to an even
    length of at least 2)."""
    if not PORT_ADDRESSES[0] <= port_address <= PORT_ADDRESSES[1]:
        raise ValueError(f"Port-Address {port_address} outside 0..32767")
    data = bytes(data)
    if len(data) > 512:
        raise ValueError("at most 512 channels")
    if len(data) % 2 or len(data) < 2:
        data += b"\x00" * (2 - len(data) if len(data) < 2 else 1)
    return (_head(OP_DMX) + bytes([0, PROTOCOL, sequence & 0xFF, physical,
                                   port_address & 0xFF, port_address >> 8])
            + len(data).to_bytes(2, "big") + data)


def art_sync() -> bytes:
    """An ArtSync packet."""
    return _head(OP_SYNC) + bytes([0, PROTOCOL, 0, 0])


def art_poll(flags: int = 0x02) -> bytes:
    """An ArtPoll (flags bit 1: send ArtPollReply whenever node conditions change)."""
    return _head(OP_POLL) + bytes([0, PROTOCOL, flags, 0])


def opcode(data: bytes) -> int | None:
    """The OpCode of an Art-Net packet, or None when ``data`` is not one."""
    if len(data) < 12 or data[:8] != ID:
        return None
    return int.from_bytes(data[8:10], "little")


@dataclass(frozen=True)
class Dmx:
    """A parsed ArtDmx: ``port_address`` (15 bits), ``sequence``, ``data``."""

    port_address: int
    sequence: int
    data: bytes


def parse_dmx(data: bytes) -> Dmx | None:
    """The ArtDmx in ``data``, or None."""
    if opcode(data) != OP_DMX or len(data) < 20:
        return None
    n = int.from_bytes(data[16:18], "big")
    if n > 512 or 18 + n > len(data):
        return None
    return Dmx(port_address=data[14] | (data[15] & 0x7F) << 8, sequence=data[12],
               data=bytes(data[18:18 + n]))


@dataclass(frozen=True)
class Node:
    """One node found by ArtPoll: ``ip``, ``short_name``, ``long_name``, ``port_addresses``
    of its output ports, ``port`` the UDP port it answered from (6454 for a real node)."""

    ip: str
    short_name: str
    long_name: str
    port_addresses: tuple[int, ...]
    port: int = PORT


def poll_reply(ip: str, short_name: str, long_name: str, port_addresses: list[int]) -> bytes:
    """An ArtPollReply for a node with up to 4 output ports on one Net and Sub-Net."""
    if not port_addresses or len(port_addresses) > 4 or \
            len({a >> 4 for a in port_addresses}) != 1:
        raise ValueError("1..4 ports sharing Net and Sub-Net")
    net, sub = port_addresses[0] >> 8, (port_addresses[0] >> 4) & 0x0F
    n = len(port_addresses)
    out = bytearray(POLL_REPLY_LEN)
    out[0:10] = _head(OP_POLL_REPLY)
    out[10:14] = socket.inet_aton(ip)
    out[14:16] = PORT.to_bytes(2, "little")
    out[18], out[19] = net, sub
    out[26:44] = short_name.encode()[:17].ljust(18, b"\x00")
    out[44:108] = long_name.encode()[:63].ljust(64, b"\x00")
    out[172:174] = n.to_bytes(2, "big")
    for i, a in enumerate(port_addresses):
        out[174 + i] = 0x80  # can output DMX512
        out[182 + i] = 0x80  # data being output
        out[190 + i] = a & 0x0F  # SwOut
    return bytes(out)


def parse_poll_reply(data: bytes) -> Node | None:
    """The node an ArtPollReply describes, or None."""
    if opcode(data) != OP_POLL_REPLY or len(data) < 207:
        return None
    net, sub = data[18] & 0x7F, data[19] & 0x0F
    n = min(int.from_bytes(data[172:174], "big"), 4)
    ports = tuple(net << 8 | sub << 4 | (data[190 + i] & 0x0F) for i in range(n)
                  if data[174 + i] & 0x80)
    return Node(ip=socket.inet_ntoa(data[10:14]),
                short_name=data[26:44].split(b"\x00")[0].decode("ascii", "replace"),
                long_name=data[44:108].split(b"\x00")[0].decode("ascii", "replace"),
                port_addresses=ports, port=int.from_bytes(data[14:16], "little"))


def discover(target: str = "255.255.255.255", port: int = PORT, timeout_s: float = 2.0,
             reply_port: int = PORT) -> list[Node]:
    """Send one ArtPoll to ``target``:``port`` and list the nodes whose ArtPollReply arrives
    within ``timeout_s`` [s] (each node once, in the order they answered). Nodes answer to
    the poller's UDP port 6454 (``reply_port``; 0 takes a free one, which the simulated node
    of `rig sim --listen artnet:` answers as well)."""
    import time

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        s.bind(("127.0.0.1" if target.startswith("127.") else "", reply_port))
        s.sendto(art_poll(), (target, port))
        nodes: dict[tuple[str, tuple[int, ...]], Node] = {}
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            s.settimeout(left)
            try:
                data, addr = s.recvfrom(1024)
            except TimeoutError:
                break
            node = parse_poll_reply(data)
            if node is not None:
                node = replace(node, port=addr[1])
                nodes.setdefault((node.ip, node.port, node.port_addresses), node)
        return list(nodes.values())
    finally:
        s.close()
