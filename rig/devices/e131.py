"""sACN (ANSI E1.31-2018) framing: the data packet a source sends, and its parse.

Layout of a data packet (all multi-byte fields big-endian; offsets in bytes):

==========  ====  =============================================================
offset      size  field
==========  ====  =============================================================
0           2     preamble size 0x0010
2           2     postamble size 0x0000
4           12    ACN packet identifier "ASC-E1.17\\0\\0\\0"
16          2     flags 0x7 and length (root layer, from offset 16)
18          4     vector VECTOR_ROOT_E131_DATA = 0x00000004
22          16    CID: the source's component identifier (a UUID)
38          2     flags and length (framing layer, from offset 38)
40          4     vector VECTOR_E131_DATA_PACKET = 0x00000002
44          64    source name, UTF-8, NUL padded
108         1     priority 0..200 (default 100)
109         2     synchronization address (0: none)
111         1     sequence number (per universe, wraps at 256)
112         1     options: bit 7 preview data, bit 6 stream terminated, bit 5 force sync
113         2     universe 1..63999
115         2     flags and length (DMP layer, from offset 115)
117         1     vector VECTOR_DMP_SET_PROPERTY = 0x02
118         1     address and data type 0xa1
119         2     first property address 0x0000
121         2     address increment 0x0001
123         2     property value count: 1 + number of slots
125         1     DMX start code 0x00
126         ≤512  the slots
==========  ====  =============================================================

Multicast address of universe u: 239.255.(u >> 8).(u & 0xff); UDP port 5568.

A universe discovery packet (§4.3, §8; sent every 10 s by a source that sends any
universe, to universe 64214's group 239.255.250.214):

==========  ====  =============================================================
offset      size  field
==========  ====  =============================================================
0           38    root layer as above, vector VECTOR_ROOT_E131_EXTENDED = 0x00000008
38          2     flags and length (framing layer, from offset 38)
40          4     vector VECTOR_E131_EXTENDED_DISCOVERY = 0x00000002
44          64    source name
108         4     reserved 0
112         2     flags and length (universe discovery layer, from offset 112)
114         4     vector VECTOR_UNIVERSE_DISCOVERY_UNIVERSE_LIST = 0x00000001
118         1     page
119         1     last page
120         2·n   the universes this source sends on, sorted, at most 512 per page
==========  ====  =============================================================

Synchronization (§6.2.4, §6.3) is not used: every data packet has sync address 0, and a
receiver acts on each universe as it arrives.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass

PORT = 5568
DISCOVERY_UNIVERSE = 64214
DISCOVERY_INTERVAL_S = 10.0  # E131_UNIVERSE_DISCOVERY_INTERVAL
VECTOR_ROOT_EXTENDED, VECTOR_EXTENDED_DISCOVERY, VECTOR_DISCOVERY_LIST = 8, 2, 1
ACN_ID = b"ASC-E1.17\x00\x00\x00"
VECTOR_ROOT_DATA, VECTOR_FRAMING_DATA, VECTOR_DMP_SET = 4, 2, 2
OPT_PREVIEW, OPT_TERMINATED, OPT_FORCE_SYNC = 0x80, 0x40, 0x20
UNIVERSES = (1, 63999)
PRIORITIES = (0, 200)


def multicast_group(universe: int) -> str:
    """The IPv4 multicast group of ``universe``: 239.255.hi.lo."""
    return f"239.255.{universe >> 8}.{universe & 0xFF}"


def stable_cid(source_name: str, host: str) -> bytes:
    """A CID that stays the same between runs of the same source on the same host (a name-
    based UUID, RFC 4122 version 5), and differs between sources or hosts."""
    return uuid.uuid5(uuid.NAMESPACE_URL, f"lamprig-sacn:{host}:{source_name}").bytes


def _fl(length: int) -> bytes:
    return (0x7000 | length).to_bytes(2, "big")


def data_packet(cid: bytes, source_name: str, universe: int, sequence: int, slots: bytes,
                priority: int = 100, preview: bool = False, terminated: bool = False,
                sync_address: int = 0) -> bytes:
    """One E1.31 data packet carrying ``slots`` (≤ 512 bytes) with start code 0."""
    if len(cid) != 16:
        raise ValueError("a CID is 16 bytes")
    if not UNIVERSES[0] <= universe <= UNIVERSES[1]:
        raise ValueError(f"universe {universe} outside {UNIVERSES[0]}..{UNIVERSES[1]}")
    if not PRIORITIES[0] <= priority <= PRIORITIES[1]:
        raise ValueError(f"priority {priority} outside 0..200")
    n = len(slots)
    if n > 512:
        raise ValueError("at most 512 slots")
    name = source_name.encode("utf-8")[:63]
    opts = (OPT_PREVIEW if preview else 0) | (OPT_TERMINATED if terminated else 0)
    dmp = (_fl(10 + 1 + n) + bytes([VECTOR_DMP_SET, 0xA1]) + (0).to_bytes(2, "big")
           + (1).to_bytes(2, "big") + (1 + n).to_bytes(2, "big") + b"\x00" + bytes(slots))
    framing = (_fl(77 + len(dmp)) + VECTOR_FRAMING_DATA.to_bytes(4, "big")
               + name.ljust(64, b"\x00") + bytes([priority]) + sync_address.to_bytes(2, "big")
               + bytes([sequence & 0xFF, opts]) + universe.to_bytes(2, "big"))
    root = _fl(22 + len(framing) + len(dmp)) + VECTOR_ROOT_DATA.to_bytes(4, "big") + cid
    return (0x0010).to_bytes(2, "big") + b"\x00\x00" + ACN_ID + root + framing + dmp


@dataclass(frozen=True)
class DataPacket:
    """A parsed data packet."""

    cid: bytes
    source_name: str
    priority: int
    sequence: int
    preview: bool
    terminated: bool
    universe: int
    start_code: int
    slots: bytes


def parse_data_packet(data: bytes) -> DataPacket | None:
    """The data packet in ``data``, or None when it is not one (other packets, bad vectors,
    lengths that disagree)."""
    if len(data) < 126 or data[4:16] != ACN_ID:
        return None
    if int.from_bytes(data[18:22], "big") != VECTOR_ROOT_DATA or \
            int.from_bytes(data[40:44], "big") != VECTOR_FRAMING_DATA or data[117] != 2:
        return None
    count = int.from_bytes(data[123:125], "big")
    if count < 1 or 125 + count > len(data) or count > 513:
        return None
    return DataPacket(cid=bytes(data[22:38]),
                      source_name=data[44:108].split(b"\x00")[0].decode("utf-8", "replace"),
                      priority=data[108], sequence=data[111],
                      preview=bool(data[112] & OPT_PREVIEW),
                      terminated=bool(data[112] & OPT_TERMINATED),
                      universe=int.from_bytes(data[113:115], "big"), start_code=data[125],
                      slots=bytes(data[126:125 + count]))


def discovery_packets(cid: bytes, source_name: str, universes: list[int]) -> list[bytes]:
    """The universe discovery packets (one page per 512 universes) listing ``universes``."""
    unis = sorted(set(universes))
    pages = [unis[i:i + 512] for i in range(0, len(unis), 512)] or [[]]
    name = source_name.encode("utf-8")[:63].ljust(64, b"\x00")
    out = []
    for page, chunk in enumerate(pages):
        udl = (_fl(8 + 2 * len(chunk)) + VECTOR_DISCOVERY_LIST.to_bytes(4, "big")
               + bytes([page, len(pages) - 1]) + b"".join(u.to_bytes(2, "big") for u in chunk))
        framing = _fl(74 + len(udl)) + VECTOR_EXTENDED_DISCOVERY.to_bytes(4, "big") + name \
            + bytes(4)
        root = _fl(22 + len(framing) + len(udl)) + VECTOR_ROOT_EXTENDED.to_bytes(4, "big") + cid
        out.append((0x0010).to_bytes(2, "big") + b"\x00\x00" + ACN_ID + root + framing + udl)
    return out
