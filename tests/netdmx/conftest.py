"""A config with OFL fixtures on sACN and Art-Net to loopback ports chosen per test."""

from __future__ import annotations

import shutil
import socket
import textwrap
from pathlib import Path

import pytest

from rig.config import load_config
from rig.devices.sim import reset_sim

OFL = Path(__file__).resolve().parents[2] / "configs" / "fixtures" / "ofl"


def free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def artnet_bound(server, port: int, timeout: float = 30.0) -> None:  # noqa: ANN001
    """Wait until a stupidArtnet.StupidArtnetServer has bound ``port``: it binds in its own
    thread, and a packet sent before is lost (a fixed 0.2 s was what the tests once gave it)."""
    import time

    end = time.monotonic() + timeout
    while True:
        sock = server.socket_server
        if sock is not None and sock.getsockname()[1] == port:
            return
        assert time.monotonic() < end, f"the Art-Net server did not bind port {port} in {timeout} s"
        time.sleep(0.01)


def capture(port: int) -> socket.socket:
    """A UDP socket on 127.0.0.1:``port`` that catches what the buses send."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", port))
    s.settimeout(10.0)
    return s


def drain(s: socket.socket, quiet: float = 0.3) -> list[bytes]:
    """Every datagram on ``s`` until it has been quiet for ``quiet`` s (10 s for the first)."""
    out = []
    s.settimeout(10.0)
    while True:
        try:
            out.append(s.recv(2048))
        except TimeoutError:
            return out
        s.settimeout(quiet)


def sacn_root(packets: list[bytes], vector: int) -> list[bytes]:
    """The E1.31 packets among ``packets`` whose root layer vector (octets 18-21) is
    ``vector`` (E1.31 Table 4-1: 0x04 data, 0x08 extended: universe discovery)."""
    return [p for p in packets if p[18:22] == vector.to_bytes(4, "big")]


def write_config(tmp: Path, sacn_bus: str, artnet_bus: str, extra: str = "") -> Path:
    (tmp / "ofl").mkdir(exist_ok=True)
    for f in OFL.glob("*.json"):
        shutil.copy(f, tmp / "ofl" / f.name)
    text = textwrap.dedent(f"""
    [[lamps]]
    name = "wash"
    position = [0.0, 0.0, 4.0]
    aim = [0.0, 0.0, -1.0]
    intensity_cd = 9000.0
    beam_deg = 20.0
    cone_deg = 31.5
    color = [1.0, 0.5, 0.25]
    level = 0.5

    [[lamps]]
    name = "fresnel"
    position = [-2.0, -2.0, 3.0]
    aim_at = [0.0, 0.0, 1.5]
    intensity_cd = 5000.0
    concentration = 5.0
    color = [1.0, 0.5, 0.25]
    level = 0.5

    [[targets]]
    name = "face"
    position = [0.0, 0.0, 1.6]
    normal = [0.0, 0.0, 1.0]
    lux = 500.0

    [rig]
    retries = 0

    [[rig.lamps]]
    lamp = "wash"
    bus = "{sacn_bus}"
    dmx = 1
    fixture = "ofl/robe-robin-ledwash-600.json"
    mode = "3rd"
    yoke = {{ axis = [0.0, 0.0, -1.0], zero = [1.0, 0.0, 0.0] }}

    [[rig.lamps]]
    lamp = "fresnel"
    bus = "{artnet_bus}"
    dmx = 1
    fixture = "ofl/arri-l7-c.json"
    mode = "P04: RGBW 8bit"
    """) + extra
    path = tmp / "rig.toml"
    path.write_text(text)
    return path


@pytest.fixture
def ports() -> tuple[int, int]:
    return free_udp_port(), free_udp_port()


@pytest.fixture
def net_cfg(tmp_path, ports):
    sp, ap = ports
    return load_config(write_config(tmp_path, f"sacn:127.0.0.1:{sp}?universe=7&priority=150",
                                    f"artnet:127.0.0.1:{ap}?universe=0"))


@pytest.fixture(autouse=True)
def _private_state(tmp_path, monkeypatch):
    """Journals, locks and the Art-Net sequence files of these tests stay in tmp_path."""
    monkeypatch.setenv("LAMPRIG_STATE_DIR", str(tmp_path / "state"))
    monkeypatch.setenv("LAMPRIG_LOCK_DIR", str(tmp_path / "locks"))
    reset_sim()
    yield
    reset_sim()
