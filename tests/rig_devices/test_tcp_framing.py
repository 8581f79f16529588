"""The Modbus TCP simulator's MBAP framing, byte for byte over raw sockets on 127.0.0.1.

Every expected reply is written out by hand from the Modbus TCP spec: MBAP = transaction id,
protocol id 0, length (unit id + PDU), unit id; then the PDU. Unit 1 holds the register
map's defaults: input 0 device_id = 19534 = 0x4C4E, holding 5 cone_sp = 3000 = 0x0BB8."""

from __future__ import annotations

import socket
import time

import pytest

READ_ID = bytes.fromhex("0001 0000 0006 01 04 0000 0001")          # tid 1: FC04 input 0, 1 reg
READ_ID_REPLY = bytes.fromhex("0001 0000 0005 01 04 02 4c4e")


def connect(tcp) -> socket.socket:
    s = socket.create_connection(("127.0.0.1", tcp.port), timeout=2.0)
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return s


def recv_exactly(s: socket.socket, n: int) -> bytes:
    out = b""
    while len(out) < n:
        chunk = s.recv(n - len(out))
        if not chunk:
            break
        out += chunk
    return out


def closed_by_server(s: socket.socket) -> bool:
    try:
        return s.recv(1) == b""
    except (ConnectionResetError, TimeoutError):
        return False


def silent(s: socket.socket, wait: float = 0.3) -> bool:
    s.settimeout(wait)
    try:
        return s.recv(1) == b""  # closed counts as silent too
    except TimeoutError:
        return True


def test_one_request_one_reply(tcp):
    with connect(tcp) as s:
        s.sendall(READ_ID)
        assert recv_exactly(s, len(READ_ID_REPLY)) == READ_ID_REPLY


def test_three_pipelined_requests_in_one_write_get_three_replies_in_order(tcp, nodes):
    reqs = (READ_ID
            + bytes.fromhex("0002 0000 0006 01 03 0005 0001")     # FC03 holding 5 (cone_sp)
            + bytes.fromhex("0003 0000 0006 01 06 0000 1234"))    # FC06 level_sp = 0x1234
    replies = (READ_ID_REPLY
               + bytes.fromhex("0002 0000 0005 01 03 02 0bb8")
               + bytes.fromhex("0003 0000 0006 01 06 0000 1234"))  # FC06 echoes the request
    with connect(tcp) as s:
        s.sendall(reqs)
        assert recv_exactly(s, len(replies)) == replies
    assert nodes[1].read_holding(0, 1) == [0x1234]  # the write landed


def test_a_request_split_over_two_writes_is_answered(tcp):
    with connect(tcp) as s:
        s.sendall(READ_ID[:5])
        time.sleep(0.05)
        s.sendall(READ_ID[5:])
        assert recv_exactly(s, len(READ_ID_REPLY)) == READ_ID_REPLY


def test_protocol_id_not_zero_is_dropped_and_the_connection_goes_on(tcp):
    foreign = bytes.fromhex("0009 0001 0006 01 04 0000 0001")  # protocol id 1
    with connect(tcp) as s:
        s.sendall(foreign)
        assert silent(s, 0.2)
        s.settimeout(2.0)
        s.sendall(READ_ID)
        assert recv_exactly(s, len(READ_ID_REPLY)) == READ_ID_REPLY
    assert tcp.dropped == 1


@pytest.mark.parametrize("header", ["0001 0000 ffff 01", "0001 0000 0000 01",
                                    "0001 0000 0001 01", "0001 0000 00ff 01"],
                         ids=["length 65535", "length 0", "length 1 (no PDU)", "length 255"])
def test_a_bad_length_closes_only_that_connection(tcp, header):
    other = connect(tcp)  # a second client, connected before, is not disturbed
    with connect(tcp) as s:
        s.sendall(bytes.fromhex(header) + READ_ID)  # a valid request right behind it
        got = b""
        while chunk := s.recv(64):
            got += chunk  # no bogus reply: the connection is closed with nothing sent
        assert got == b""
    with other:
        other.sendall(READ_ID)
        assert recv_exactly(other, len(READ_ID_REPLY)) == READ_ID_REPLY
    with connect(tcp) as s:  # and the next connection works
        s.sendall(READ_ID)
        assert recv_exactly(s, len(READ_ID_REPLY)) == READ_ID_REPLY
    assert tcp.closed_bad == 1


@pytest.mark.parametrize("request_hex,reply_hex", [
    ("0001 0000 0006 01 01 0000 0008", "0001 0000 0003 01 81 01"),  # read coils: no coils
    ("0001 0000 0006 01 02 0000 0008", "0001 0000 0003 01 82 01"),  # read discrete inputs
    ("0001 0000 0006 01 03 0000 007e", "0001 0000 0003 01 83 03"),  # 126 registers > 125
    ("0001 0000 0006 01 03 001a 0001", "0001 0000 0003 01 83 02"),  # holding 26: past the end
    ("0001 0000 0006 01 06 0009 0000", "0001 0000 0003 01 86 03"),  # commit = 0 refused
], ids=["FC01", "FC02", "FC03x126", "FC03 past end", "commit 0"])
def test_exception_replies(tcp, request_hex, reply_hex):
    reply = bytes.fromhex(reply_hex)
    with connect(tcp) as s:
        s.sendall(bytes.fromhex(request_hex))
        assert recv_exactly(s, len(reply)) == reply


def test_unknown_unit_is_silent_and_the_connection_goes_on(tcp):
    with connect(tcp) as s:
        s.sendall(bytes.fromhex("0001 0000 0006 07 04 0000 0001"))  # unit 7 does not exist
        assert silent(s, 0.2)
        s.settimeout(2.0)
        s.sendall(READ_ID)
        assert recv_exactly(s, len(READ_ID_REPLY)) == READ_ID_REPLY


def test_stop_closes_open_connections(nodes):
    from rig.sim.tcp import TcpNodeServer

    srv = TcpNodeServer(nodes).start()
    s = connect(srv)
    s.sendall(READ_ID)
    assert recv_exactly(s, len(READ_ID_REPLY)) == READ_ID_REPLY
    srv.stop()
    assert closed_by_server(s)
    s.close()
