"""`rig sim --fault ... --log ... --control ...`: each fault class set by the flag, seen by
an outside client over TCP (a raw socket speaking MBAP) or on the RTU pty, and in the traffic
log; the control API and commands on stdin read the state and set faults at run time by
the same parser.

One `rig sim` process serves the studio (lamp units 1, 2; sensors 10..13) with a different
fault on each unit, so the module costs one start-up. Register addresses are those of
docs/registers.md (cone_sp 5, commit 9; inputs: faults 6, stall_cone bit 4, cone_pos 12)."""

from __future__ import annotations

import json
import os
import select
import socket
import struct
import termios
import time
import tty
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from rig.cli import main
from rig.sim.control import ControlServer
from rig.sim.fault_spec import FaultSpecError, Injector, apply_spec, check_fields, parse_fault
from rig.sim.node import LampNode
from rig.sim.rtu import PtyRtuServer, crc16
from rig.sim.tcp import TcpNodeServer
from rig.sim.traffic import TrafficLog
from tests.rig_devices.test_sim_command import STUDIO, one_line_error
from tests.support.servers import RigSim

#: under pytest-xdist (scripts/test: --dist loadgroup) on one worker: one `rig sim` in all
pytestmark = pytest.mark.xdist_group("rig_devices.test_sim_faults")

ROOT = Path(__file__).resolve().parents[2]
FAULTS = ["unit=1 drop_replies=2 drop_fc=3", "unit=2 stall=cone corrupt_crc=1",
          "unit=10 exception=6 exception_count=2 exception_fc=4", "unit=11 drop_requests=1",
          "unit=12 delay_s=0.4 delay_count=1", "unit=13 disconnect_after=1"]


class Sim(RigSim):
    def __init__(self, tmp: Path) -> None:
        self.log = tmp / "traffic.jsonl"
        args = ["--no-pace", "--log", str(self.log), "--control", "127.0.0.1:0"]
        for f in FAULTS:
            args += ["--fault", f]
        super().__init__(STUDIO, "modbus-tcp:127.0.0.1:0", "modbus-rtu:pty", args=tuple(args),
                         tmp=tmp)
        self.port = int(self.where["TCP"].rpartition(":")[2])
        self.pty, self.control = self.where["PTY"], self.where["CONTROL"]

    def call(self, method: str, path: str, body: object = None) -> tuple[int, dict]:
        """(status, JSON answer) of the control API."""
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.control + path, data=data, method=method)
        try:
            with urllib.request.urlopen(req, timeout=30) as r:  # a loaded machine
                return r.status, json.load(r)
        except urllib.error.HTTPError as exc:
            return exc.code, json.load(exc)

    def records(self, unit: int) -> list[dict]:
        return [r for r in map(json.loads, self.log.read_text().splitlines())
                if r["unit"] == unit]


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    with Sim(tmp_path_factory.mktemp("hil")) as s:
        yield s
        assert s.stop()[0] == 0


class Client:
    """A Modbus TCP client written from the spec: MBAP header, PDU, one reply per request."""

    def __init__(self, port: int, timeout: float = 30.0) -> None:
        """``timeout`` [s] for a reply that is due: generous, since `rig sim` on a loaded
        machine can take far longer than the 0.3 s this once was (see :meth:`silent`)."""
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout)
        self.tid = 0

    def silent(self, unit: int, pdu: bytes, within: float = 0.3) -> bool:
        """No reply to this request within ``within`` [s] (a dropped request or reply)."""
        due = self.sock.gettimeout()
        self.sock.settimeout(within)
        try:
            return self.ask(unit, pdu) is None
        finally:
            self.sock.settimeout(due)

    def ask(self, unit: int, pdu: bytes) -> bytes | None:
        """The reply PDU, or None when none came within the timeout."""
        self.tid += 1
        self.sock.sendall(struct.pack(">HHHB", self.tid, 0, len(pdu) + 1, unit) + pdu)
        try:
            head = self.sock.recv(7)
        except TimeoutError:
            return None
        if not head:
            raise ConnectionError("closed by the server")
        tid, _, length, _ = struct.unpack(">HHHB", head)
        assert tid == self.tid
        return self.sock.recv(length - 1)

    def close(self) -> None:
        self.sock.close()


def read(fc: int, address: int, count: int) -> bytes:
    return struct.pack(">BHH", fc, address, count)


def write(address: int, *words: int) -> bytes:
    return struct.pack(f">BHHB{len(words)}H", 16, address, len(words), 2 * len(words), *words)


def test_drop_replies_of_one_function_code_are_acted_on_not_answered(sim):
    c = Client(sim.port)
    assert c.ask(1, read(4, 0, 1))[:2] == b"\x04\x02"  # FC04: not counted
    assert c.ask(1, write(0, 1000)) == write(0, 1000)[:5]  # FC16 neither
    assert c.silent(1, read(3, 0, 1))
    assert c.silent(1, read(3, 0, 1))
    c.close()
    c = Client(sim.port)  # a late reply must not be taken for the next one
    assert c.ask(1, read(3, 0, 1)) == b"\x03\x02" + struct.pack(">H", 1000)
    c.close()
    replies = [r for r in sim.records(1) if r["dir"] == "reply"]
    assert [(r["fc"], r["sent"], r["injected"]) for r in replies] == [
        (4, True, []), (16, True, []), (3, False, ["drop_replies"]),
        (3, False, ["drop_replies"]), (3, True, [])]


def rtu_ask(path: str, unit: int, pdu: bytes) -> bytes:
    frame = bytes([unit]) + pdu
    return rtu_send(path, frame + struct.pack("<H", crc16(frame)))


def rtu_send(path: str, frame: bytes, first_s: float = 5.0) -> bytes:
    """What came back on the pty after writing ``frame``."""
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
    try:
        tty.setraw(fd)
        termios.tcflush(fd, termios.TCIOFLUSH)
        os.write(fd, frame)
        out, wait = b"", first_s  # the first byte may be slow on a loaded machine
        while select.select([fd], [], [], wait)[0]:
            out += os.read(fd, 256)
            wait = 0.2
        return out
    finally:
        os.close(fd)


def test_corrupt_crc_on_rtu_then_a_stalled_cone_over_tcp(sim):
    bad = rtu_ask(sim.pty, 2, read(4, 6, 1))
    assert len(bad) == 7 and bad[:3] == b"\x02\x04\x02"
    assert crc16(bad[:-2]) != bad[-2] | bad[-1] << 8  # the client must discard it
    good = rtu_ask(sim.pty, 2, read(4, 6, 1))
    assert crc16(good[:-2]) == good[-2] | good[-1] << 8
    c = Client(sim.port)
    for unit in (1, 2):
        assert c.ask(unit, write(5, 5000)) is not None and c.ask(unit, write(9, 7))
    # the stall latches after a while of sim time, and unit 1 needs a moment to move: both are
    # waited for (a fixed 0.3 s was all a loaded machine might give `rig sim`)
    deadline = time.monotonic() + 60.0
    while True:
        stalled, moving = c.ask(2, read(4, 6, 7)), c.ask(1, read(4, 6, 7))
        faults2, cone2 = struct.unpack(">H", stalled[2:4])[0], struct.unpack(">h", stalled[14:16])
        faults1, cone1 = struct.unpack(">H", moving[2:4])[0], struct.unpack(">h", moving[14:16])
        if faults2 & 1 << 4 and cone1 != (3000,) or time.monotonic() > deadline:
            break
        time.sleep(0.02)
    assert faults2 & 1 << 4 and cone2 == (3000,)  # stall_cone latched, never moved
    assert not faults1 & 1 << 4 and cone1 != (3000,)  # unit 1 moves the same command
    c.close()
    rtu = [r for r in sim.records(2) if r["bus"].startswith("modbus-rtu:")]
    assert [(r["dir"], r["injected"]) for r in rtu] == [
        ("request", []), ("reply", ["corrupt_crc"]), ("request", []), ("reply", [])]
    assert rtu[1]["bytes"] == bad.hex() and rtu[0]["bytes"][:6] == "020400"


def test_exception_count_and_function_code(sim):
    c = Client(sim.port)
    assert c.ask(10, read(3, 0, 1)) == b"\x83\x02"  # FC03: a sensor's own refusal
    assert c.ask(10, read(4, 0, 2)) == b"\x84\x06"
    assert c.ask(10, read(4, 0, 2)) == b"\x84\x06"
    assert c.ask(10, read(4, 0, 2))[:2] == b"\x04\x04"
    c.close()
    requests = [r["injected"] for r in sim.records(10) if r["dir"] == "request"]
    assert requests == [[], ["exception"], ["exception"], []]


def test_drop_requests_then_delay(sim):
    c = Client(sim.port)
    assert c.silent(11, read(4, 0, 1))
    assert c.ask(11, read(4, 0, 1))[:2] == b"\x04\x02"
    c.close()
    assert [(r["dir"], r["injected"]) for r in sim.records(11)] == [
        ("request", ["drop_requests"]), ("request", []), ("reply", [])]
    c = Client(sim.port)
    t0 = time.monotonic()
    assert c.ask(12, read(4, 0, 1))[:2] == b"\x04\x02"
    slow = time.monotonic() - t0
    assert c.ask(12, read(4, 0, 1))[:2] == b"\x04\x02"
    # the delay is at least its 0.4 s; that it hit the first reply only is the records' word
    # (a wall-clock bound on the second reply, < 0.35 s, is what a loaded machine breaks)
    assert slow >= 0.4, slow
    c.close()
    assert [r["injected"] for r in sim.records(12) if r["dir"] == "reply"] == [["delay_s"],
                                                                                []]


def test_disconnect_after_closes_and_stays_silent(sim):
    c = Client(sim.port)
    assert c.ask(13, read(4, 0, 1))[:2] == b"\x04\x02"
    with pytest.raises(ConnectionError):
        c.ask(13, read(4, 0, 1))
    c.close()
    c = Client(sim.port)
    with pytest.raises(ConnectionError):  # still gone on a new connection
        c.ask(13, read(4, 0, 1))
    c.close()
    assert [r["injected"] for r in sim.records(13) if r["dir"] == "request"] == [
        [], ["disconnect_after"], ["disconnected"]]


@pytest.mark.parametrize("spec,words", [
    ("unit=1 drop_replys=3", ("unknown fault 'drop_replys' (did you mean 'drop_replies'?)",)),
    ("unit=1 stall=con", ("stall: unknown motor 'con' (did you mean 'cone'?)",)),
    ("unit=1 delay_s=-1", ("delay_s: must be a delay 0..60 [s], not '-1'",)),
    ("unit=1 drop_rate=1.5", ("drop_rate: must be a rate 0..1",)),
    ("unit=1 exception=x", ("exception: must be an exception code 1..255, not 'x'",)),
    ("unit=1 drop_replies=2.5", ("drop_replies: must be a count >= 0",)),
    ("unit=9 drop_replies=1", ("unit 9 is not served (units [1, 2, 10, 11, 12, 13])",)),
    ("drop_replies=1", ("names no unit",)),
    ("unit=1 drop_replies", ("'drop_replies' is not field=value",)),
    ("unit=1", ("sets no fault",)),
    ("unit=1 corrupt_crc=1", ("corrupt_crc: only an RTU line has a CRC to corrupt (Modbus TCP "
                              "frames have none)",)),
    ("unit=10 stall=cone", ("stall: unit 10 is a sensor, it has no motors to stall",)),
])
def test_bad_fault_specs_are_one_line(capsys, spec, words):
    assert main(["sim", STUDIO, "--listen", "modbus-tcp:127.0.0.1:0", "--fault", spec]) == 2
    one_line_error(capsys.readouterr().err, f"--fault: key '{spec}'", *words)


def test_fields_as_text_or_json_values_alike():
    assert parse_fault("unit=2 stall=cone,door_x_min delay_s=0.25 exception=6").fields == \
        check_fields({"stall": ["door_x_min", "cone"], "delay_s": 0.25, "exception": 6}) == {
            "stall": {"cone", "door_x_min"}, "delay_s": 0.25, "exception": 6,
            "exception_count": 1}
    with pytest.raises(FaultSpecError, match="drop_replies: must be a count"):
        check_fields({"drop_replies": True})


def pipelined_drops(seed: int, rate: float, n: int, log: TrafficLog, field: str = "drop_rate"
                    ) -> set[int]:
    """The transaction ids of ``n`` pipelined reads that got no reply from a node with
    ``drop_rate`` (or ``drop_request_rate``); the log must list exactly those as dropped."""
    node = LampNode(1)
    apply_spec(node.faults, check_fields({field: rate}), seed=seed, unit=1)
    with TcpNodeServer({1: node}, log=log) as srv:
        with socket.create_connection(("127.0.0.1", srv.port), timeout=0.3) as s:
            s.sendall(b"".join(struct.pack(">HHHB", t, 0, 6, 1) + read(3, 0, 1)
                               for t in range(n)))
            got = b""
            try:
                while len(got) < 11 * n and (data := s.recv(4096)):
                    got += data
            except TimeoutError:
                pass
    answered = {struct.unpack_from(">H", got, i)[0] for i in range(0, len(got), 11)}
    return set(range(n)) - answered


def test_drop_rate_is_seeded_and_near_its_rate(tmp_path):
    log = TrafficLog(tmp_path / "t.jsonl")
    a, b, other = (pipelined_drops(s, 0.3, 200, log) for s in (7, 7, 8))
    log.close()
    assert a == b != other
    assert 35 <= len(a) <= 85 and 35 <= len(other) <= 85  # 60 ± 3.5 σ of Binomial(200, 0.3)
    dropped = [r for r in map(json.loads, (tmp_path / "t.jsonl").read_text().splitlines())
               if r["dir"] == "reply" and not r["sent"]]
    assert all(r["injected"] == ["drop_rate"] for r in dropped)
    assert len(dropped) == len(a) + len(b) + len(other)


def test_drop_request_rate_is_seeded_apart_from_the_reply_rate(tmp_path):
    log = TrafficLog(tmp_path / "t.jsonl")
    a, b = (pipelined_drops(7, 0.3, 200, log, "drop_request_rate") for _ in range(2))
    replies = pipelined_drops(7, 0.3, 200, log)
    log.close()
    assert a == b != replies  # its own generator: not the reply rate's draws
    assert 35 <= len(a) <= 85  # 60 ± 3.5 σ of Binomial(200, 0.3)
    lines = [json.loads(t) for t in (tmp_path / "t.jsonl").read_text().splitlines()]
    lost = [r for r in lines if r["dir"] == "request" and r["injected"]]
    assert all(r["injected"] == ["drop_request_rate"] for r in lost)
    assert len(lost) == 2 * len(a)  # and no reply line for them: never acted on
    assert sum(r["dir"] == "reply" for r in lines) == 3 * 200 - 2 * len(a)


def test_a_frame_with_a_bad_crc_is_logged_not_acted_on(tmp_path):
    log = TrafficLog(tmp_path / "t.jsonl")
    node = LampNode(1)
    with PtyRtuServer({1: node}, pace=False, log=log) as srv:
        frame = bytes([1]) + write(6, 1234)
        bad = frame + struct.pack("<H", crc16(frame) ^ 0x0101)
        assert rtu_send(srv.path, bad, first_s=1.0) == b""  # no answer to a bad CRC
        assert rtu_ask(srv.path, 1, read(3, 6, 1))[:5] == bytes([1, 3, 2, 0, 0])
    log.close()
    lines = [json.loads(t) for t in (tmp_path / "t.jsonl").read_text().splitlines()]
    assert lines[0] == {**lines[0], "dir": "request", "unit": 1, "fc": 16, "bytes": bad.hex(),
                        "injected": [], "bad_crc": True}
    assert [r["dir"] for r in lines[1:]] == ["request", "reply"]
    assert "bad_crc" not in lines[1] and srv.bad_crc == 1


def test_the_control_token_is_asked_of_every_request():
    node = LampNode(1)
    srv = ControlServer(Injector({1: node}), "127.0.0.1", 0, token="s3cret").start()
    try:
        for headers in ({}, {"Authorization": "Bearer wrong"}, {"Authorization": "s3cret"}):
            for method, path, body in (("GET", "/units", None), ("GET", "/units?token=x", None),
                                       ("POST", "/units/1/faults", b'{"drop_replies": 3}')):
                req = urllib.request.Request(srv.url + path, data=body, method=method,
                                             headers=headers)
                with pytest.raises(urllib.error.HTTPError) as exc:
                    urllib.request.urlopen(req, timeout=10)
                assert exc.value.code == 401, (headers, path)
                assert "needs the control token" in json.load(exc.value)["error"]
        assert node.faults.drop_replies == 0  # nothing was changed
        req = urllib.request.Request(srv.url + "/units/1/faults", data=b'{"drop_replies": 3}',
                                     method="POST", headers={"Authorization": "Bearer s3cret"})
        with urllib.request.urlopen(req, timeout=10) as r:
            assert r.status == 200 and json.load(r)["faults"]["drop_replies"] == 3
        with urllib.request.urlopen(srv.url + "/units?token=s3cret", timeout=10) as r:
            assert json.load(r)["units"]["1"]["faults"]["drop_replies"] == 3
    finally:
        srv.stop()


@pytest.mark.parametrize("extra,words", [
    (["--control", "0.0.0.0:0"], ("--control: key '0.0.0.0:0'", "not a loopback address",
                                  "give --token TOKEN (or --token-file PATH) to serve it there")),
    (["--token", "x"], ("--token", "give --control HOST:PORT too")),
    (["--control", "127.0.0.1:0", "--token", " "], ("--token", "must not be empty")),
    (["--firmware", "/nonexistent/lampnode-sim"], ("--firmware", "cannot run")),
    (["--firmware", "x", "--speed", "4"], ("--firmware", "runs in real time")),
])
def test_control_and_firmware_options_refused_in_one_line(capsys, extra, words):
    assert main(["sim", STUDIO, "--listen", "modbus-tcp:127.0.0.1:0", *extra]) == 2
    one_line_error(capsys.readouterr().err, *words)


def test_token_file_and_variable_refused_in_one_line(capsys, tmp_path, monkeypatch):
    empty, secret = tmp_path / "empty", tmp_path / "secret"
    empty.write_text("\n  \nsecond line\n")
    secret.write_text("s3cret\n")
    listen = ["sim", STUDIO, "--listen", "modbus-tcp:127.0.0.1:0"]
    for extra, words in [
        (["--control", "127.0.0.1:0", "--token", "x", "--token-file", str(secret)],
         ("--token", "give one of --token and --token-file, not both")),
        (["--token-file", str(secret)], (f"--token-file: key '{secret}'",
                                         "give --control HOST:PORT too")),
        (["--control", "127.0.0.1:0", "--token-file", str(tmp_path / "nope")],
         ("--token-file", "cannot read the token: No such file or directory")),
        (["--control", "127.0.0.1:0", "--token-file", str(empty)],
         (f"--token-file: key '{empty}'", "first line is empty")),
    ]:
        assert main([*listen, *extra]) == 2
        one_line_error(capsys.readouterr().err, *words)
    monkeypatch.setenv("LAMPRIG_SIM_TOKEN", " ")
    assert main([*listen, "--control", "127.0.0.1:0"]) == 2
    one_line_error(capsys.readouterr().err, "environment LAMPRIG_SIM_TOKEN", "must not be empty")


def test_the_token_from_a_file_or_the_environment_stays_out_of_ps(tmp_path):
    """`--token-file` (which wins over LAMPRIG_SIM_TOKEN) guards the control API as --token
    does, and the token is nowhere in the process's command line (what `ps` shows)."""
    from argparse import Namespace

    from rig.commands.sim import control_token

    os.environ.pop("LAMPRIG_SIM_TOKEN", None)
    ns = dict(token=None, token_file=None, control="127.0.0.1:0")
    assert control_token(Namespace(**ns)) is None
    os.environ["LAMPRIG_SIM_TOKEN"] = "from-env"
    try:
        assert control_token(Namespace(**ns)) == "from-env"
        assert control_token(Namespace(**{**ns, "token": "flag"})) == "flag"
        assert control_token(Namespace(**{**ns, "control": None})) is None  # ignored then
    finally:
        del os.environ["LAMPRIG_SIM_TOKEN"]
    secret = tmp_path / "token"
    secret.write_text("s3cret-from-file\n")
    with RigSim(STUDIO, "modbus-tcp:127.0.0.1:0", tmp=tmp_path, env={
            "LAMPRIG_SIM_TOKEN": "from-env"},
            args=("--control", "127.0.0.1:0", "--token-file", str(secret))) as sim:
        cmdline = Path(f"/proc/{sim.proc.pid}/cmdline").read_bytes()
        assert b"--token-file" in cmdline and b"s3cret" not in cmdline
        url = sim.where["CONTROL"] + "/units"
        for tok in (None, "from-env"):
            req = urllib.request.Request(url, headers={"Authorization": f"Bearer {tok}"}
                                         if tok else {})
            with pytest.raises(urllib.error.HTTPError) as exc:
                urllib.request.urlopen(req, timeout=30)
            assert exc.value.code == 401
        req = urllib.request.Request(url, headers={"Authorization": "Bearer s3cret-from-file"})
        with urllib.request.urlopen(req, timeout=30) as r:
            assert r.status == 200 and "1" in json.load(r)["units"]


def test_control_api_state_faults_and_reconnect(sim):
    status, units = sim.call("GET", "/units")
    assert status == 200 and sorted(units["units"], key=int) == ["1", "2", "10", "11", "12",
                                                                  "13"]
    u2 = units["units"]["2"]
    assert u2["kind"] == "lamp" and u2["faults"]["stall"] == ["cone"]
    assert u2["state"]["faults"] & 1 << 4 and u2["state"]["targets"]["cone"] == 5000
    assert units["units"]["10"]["kind"] == "sensor"
    assert units["units"]["13"]["faults"]["disconnected"] is True
    status, ans = sim.call("POST", "/units/2/faults", {"drop_requests": 1, "stall": []})
    assert status == 200 and ans["faults"]["drop_requests"] == 1 and ans["faults"]["stall"] == []
    c = Client(sim.port)
    assert c.silent(2, read(4, 6, 1))
    assert c.ask(2, read(4, 6, 1))[:2] == b"\x04\x02"
    assert sim.call("POST", "/units/13/reconnect") == (200, {"unit": 13, "faults": {
        **units["units"]["13"]["faults"], "disconnect_after": None, "disconnected": False}})
    assert c.ask(13, read(4, 0, 1))[:2] == b"\x04\x02"
    c.close()
    assert [r["injected"] for r in sim.records(2) if r["dir"] == "request"][-2:] == [
        ["drop_requests"], []]


@pytest.mark.parametrize("method,path,body,status,words", [
    ("POST", "/units/1/faults", {"drop_replys": 1}, 400,
     "unknown fault 'drop_replys' (did you mean 'drop_replies'?)"),
    ("POST", "/units/1/faults", {"delay_s": "x"}, 400, "delay_s: must be a delay 0..60 [s]"),
    ("POST", "/units/1/faults", [1], 400, "must be a JSON object of fault fields"),
    ("POST", "/units/9/faults", {"drop_replies": 1}, 404, "unit 9 is not served"),
    ("POST", "/units/1/nothing", {}, 404, "no such path"),
    ("GET", "/nodes", None, 404, "no such path"),
])
def test_control_api_refuses_bad_requests_in_one_line(sim, method, path, body, status, words):
    got, ans = sim.call(method, path, body)
    assert got == status and words in ans["error"] and "\n" not in ans["error"]
    assert sim.call("GET", "/units")[1]["units"]["1"]["faults"]["delay_s"] == 0.0  # unchanged


def test_stdin_commands_set_faults_as_the_flag_does(sim):
    ok = sim.say("fault unit=11 drop_replies=1 delay_s=0")
    assert ok.startswith("OK ") and json.loads(ok[3:])["faults"]["drop_replies"] == 1
    c = Client(sim.port)
    assert c.silent(11, read(4, 0, 1))
    assert c.ask(11, read(4, 0, 1))[:2] == b"\x04\x02"
    c.close()
    assert [(r["sent"], r["injected"]) for r in sim.records(11) if r["dir"] == "reply"][-2:] \
        == [(False, ["drop_replies"]), (True, [])]
    state = sim.say("state 2")
    assert state.startswith("STATE ") and list(json.loads(state[6:])["units"]) == ["2"]
    assert sim.say("fault unit=1 drop_replys=1") == (
        "ERROR unknown fault 'drop_replys' (did you mean 'drop_replies'?); faults: "
        "drop_replies, drop_fc, drop_requests, delay_s, delay_count, corrupt_crc, exception, "
        "exception_count, exception_fc, disconnect_after, stall, drop_rate, drop_request_rate")
    assert sim.say("reconnect 9") == "ERROR unit 9 is not served (units [1, 2, 10, 11, 12, 13])"
    assert sim.say("stall cone").startswith("ERROR unknown command")
