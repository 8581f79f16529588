"""The console's HTTP API against `rig serve` on the simulated rig (a subprocess on a free
loopback port), every lux checked against the hand-derived value of serving.BULBS."""

from __future__ import annotations

import json
import signal
import threading

import pytest

from tests.console.serving import BULBS, Server, bulbs_lux

#: under pytest-xdist (scripts/test: --dist loadgroup) on one worker: one `rig serve` in all
pytestmark = pytest.mark.xdist_group("console.test_api")

FULL = 65535


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("console-api")
    cfg = tmp / "bulbs.toml"
    cfg.write_text(BULBS)
    server = Server([str(cfg)], tmp)
    server.cfg, server.tmp = cfg, tmp
    yield server
    server.stop()


def synced(s):
    """The twin has predicted the state now shown (lux belong to these faders)."""
    return s["twin"]["version"] == s["version"]


def reported_level(s, lamp):
    r = s["lamps"][lamp]["reported"]
    return None if r is None else r["level"]


def set_lamp(served, lamp, **body):
    return served.ok("POST", f"/api/lamps/{lamp}", body)


def test_state_has_the_contract_fields(served):
    s = served.state()
    for name in ("bulb", "side", "loose"):
        assert {"level", "cone_deg", "doors_deg", "reported", "online"} <= set(s["lamps"][name])
    assert set(s["targets"]["floor"]) >= {"lux", "wish", "measured"}
    assert s["targets"]["floor"]["wish"] == 55.0
    assert {"cue", "blackout", "grand_master"} <= set(s)
    assert s["lamps"]["bulb"]["online"] is True  # a lamp node answers the poll
    assert s["lamps"]["loose"]["device"] is None  # not patched
    assert served.ok("GET", "/openapi.json")["paths"]["/api/lamps/{name}"]["post"]


def test_state_names_the_bus_a_lamp_really_uses(served):
    """`rig serve --backend URL` (here the default, sim): the state's device.bus was the
    patch's URL (modbus-rtu:/dev/ttyUSB0...), not the bus the console drove (session 5)."""
    s = served.state()
    assert s["lamps"]["bulb"]["device"]["bus"] == "sim"
    assert s["lamps"]["side"]["device"]["bus"] == "sim"


def test_fader_reaches_the_device_and_the_prediction(served):
    set_lamp(served, "bulb", level=0.37)
    set_lamp(served, "side", level=0.5)
    want, want_side = round(0.37 * FULL) / FULL, round(0.5 * FULL) / FULL
    # Each device reports on its own poll: wait for both (the side's report once lagged the
    # bulb's, and the test read the side's level from the fader before).
    s = served.wait(lambda s: reported_level(s, "bulb") == pytest.approx(want, abs=1e-12)
                    and reported_level(s, "side") == pytest.approx(want_side, abs=1e-12)
                    and synced(s), "the bulb's device at 0.37 and the side's at 0.5")
    assert s["lamps"]["bulb"]["level"] == 0.37 and s["lamps"]["side"]["level"] == 0.5
    assert s["targets"]["floor"]["lux"] == pytest.approx(bulbs_lux(0.37, 0.5), rel=1e-9)
    set_lamp(served, "bulb", cone_deg=40.0, doors_deg={"x_min": -30.0})
    s = served.wait(lambda s: s["lamps"]["bulb"]["reported"]["cone_deg"] == 40.0
                    and s["lamps"]["bulb"]["reported"]["doors_deg"]["x_min"] == -30.0,
                    "the motors at the new cone and door")
    assert s["lamps"]["bulb"]["doors_deg"]["x_max"] != -30.0  # a partial doors table


def cli_message(served, body, capsys, lamp="bulb"):
    """What `rig apply` prints for the same lamp object in a settings file (the CLI's own
    main, in this process)."""
    from rig.cli import main

    f = served.tmp / "bad.json"
    f.write_text(json.dumps({"lamps": {lamp: body}}))
    capsys.readouterr()
    code = main(["apply", str(f), "--config", str(served.cfg), "--dry-run", "--backend",
                 "sim"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    return err.strip().removeprefix("rig: error: ")


@pytest.mark.parametrize("body,status", [
    ({"level": 1.5}, 400),             # the settings file's range
    ({"level": 0.95}, 400),            # the patch's level_max
    ({"cone_deg": 95.0}, 400),         # beyond the cone motor's travel
    ({"flaps": {"x_max": 0.5}}, 400),  # no device moves flaps
    ({"colour": 1}, 400),              # an unknown key
])
def test_bad_values_get_the_cli_message_and_nothing_is_sent(served, body, status, capsys):
    before = served.idle()
    level = served.state()["lamps"]["bulb"]["level"]
    code, got = served.request("POST", "/api/lamps/bulb", body)
    assert code == status, got
    expect = cli_message(served, body, capsys)
    # the same message, the request named where `rig apply` names the settings file
    assert got["detail"].replace("POST /api/lamps/bulb", "FILE") == \
        expect.replace(str(served.tmp / "bad.json"), "FILE"), (got, expect)
    assert "\n" not in got["detail"]
    after = served.idle()
    assert after["buses"] == before["buses"]  # nothing asked of any bus
    assert served.state()["lamps"]["bulb"]["level"] == level


def test_unknown_lamp_is_404_and_unpatched_lamp_refused(served):
    code, got = served.request("POST", "/api/lamps/nope", {"level": 0.5})
    assert code == 404 and got["detail"] == ("POST /api/lamps/nope: lamp 'nope': no lamp of "
                                             "this name in the config")
    code, got = served.request("POST", "/api/lamps/loose", {"level": 0.5})
    assert code == 400 and "is not patched to any device" in got["detail"]
    code, got = served.request("POST", "/api/grand_master", {"value": 2})
    assert code == 400 and "must be a number in 0..1, got 2" in got["detail"]
    code, got = served.request("POST", "/api/lamps/bulb", [1, 2])
    assert code == 400 and got["detail"].startswith("POST /api/lamps/bulb: body")


@pytest.mark.parametrize("method,path,body,key", [
    ("POST", "/api/grand_master", {"valu": 0.5}, "valu"),
    ("POST", "/api/blackout", {"of": True}, "of"),
    ("POST", "/api/lamps/bulb/park", {"levl": 0.3}, "levl"),
    ("POST", "/api/cues", {"fade": 2.0}, "fade"),
    ("PATCH", "/api/cues/1", {"fade": 3.0}, "fade"),
    ("POST", "/api/blind", {"cues": "1"}, "cues"),
    ("POST", "/api/plan", {"wish": {"floor": 10.0}}, "wish"),
    ("POST", "/api/view", {"camra": "top"}, "camra"),
])
def test_a_typo_in_a_body_key_is_refused_not_ignored(served, method, path, body, key):
    """A misspelt key was ignored: the grand master read as missing ("got None"), blackout
    toggled, a cue recorded without its fade, a plan made from the whole brief (session 5)."""
    before = served.state()
    code, got = served.request(method, path, body)
    assert code == 400, got
    assert got["detail"].startswith(f"{method} {path}: key '{key}': unknown key"), got
    after = served.state()
    for k in ("grand_master", "blackout", "cues", "blind"):
        assert after[k] == before[k], k
    assert after["lamps"]["bulb"]["parked"] == before["lamps"]["bulb"]["parked"]


def test_a_view_of_no_camera_names_the_request(served):
    code, got = served.request("POST", "/api/view", {"camera": "nope"})
    assert code == 400 and got["detail"].startswith("POST /api/view: key 'camera': no camera")


def test_grand_master_blackout_and_park(served):
    set_lamp(served, "bulb", level=0.8)
    set_lamp(served, "side", level=0.4)
    served.ok("POST", "/api/grand_master", {"value": 0.5})
    want = round(0.4 * FULL) / FULL
    s = served.wait(lambda s: reported_level(s, "bulb") == pytest.approx(want, abs=1e-12)
                    and synced(s), "the bulb at half its fader")
    assert s["lamps"]["bulb"]["level"] == 0.8 and s["lamps"]["bulb"]["output"] == 0.4
    assert s["targets"]["floor"]["lux"] == pytest.approx(bulbs_lux(0.4, 0.2), rel=1e-9)
    served.ok("POST", "/api/lamps/bulb/park", {"level": 0.6})
    s = served.wait(lambda s: reported_level(s, "bulb") == pytest.approx(
        round(0.6 * FULL) / FULL, abs=1e-12) and synced(s), "the bulb parked at 0.6")
    assert s["targets"]["floor"]["lux"] == pytest.approx(bulbs_lux(0.6, 0.2), rel=1e-9)
    assert served.ok("POST", "/api/blackout")["blackout"] is True
    s = served.wait(lambda s: reported_level(s, "bulb") == 0.0 and synced(s), "blackout")
    assert s["targets"]["floor"]["lux"] == pytest.approx(5.0, rel=1e-12)  # ambient only
    assert s["lamps"]["side"]["output"] == 0.0
    assert served.ok("POST", "/api/blackout")["blackout"] is False  # the same button undoes
    s = served.wait(lambda s: reported_level(s, "bulb") == pytest.approx(
        round(0.6 * FULL) / FULL, abs=1e-12) and synced(s), "blackout released")
    served.ok("DELETE", "/api/lamps/bulb/park")
    served.ok("POST", "/api/grand_master", {"value": 1.0})
    served.wait(lambda s: reported_level(s, "bulb") == pytest.approx(
        round(0.8 * FULL) / FULL, abs=1e-12), "the bulb back at its fader")


def test_a_flood_is_coalesced_and_the_last_value_wins(served):
    before = served.idle()["buses"]["sim"]
    values = [round(0.002 * k, 3) for k in range(1, 201)]

    def drive(part):
        for v in part:
            set_lamp(served, "bulb", level=v)

    other = threading.Thread(target=drive, args=(values[:100],))  # two clients at once
    other.start()
    drive(values[100:150])
    other.join()
    drive(values[150:])
    after = served.idle()["buses"]["sim"]
    asked = after["asked"] - before["asked"]
    sent = after["applies"] - before["applies"]
    assert asked == 200 and 1 <= sent <= asked
    s = served.wait(lambda s: reported_level(s, "bulb") == pytest.approx(
        round(0.4 * FULL) / FULL, abs=1e-12), "the last value on the device")
    assert s["lamps"]["bulb"]["level"] == 0.4


def test_cues_record_go_with_fade_back_and_the_cue_file(served):
    set_lamp(served, "bulb", level=0.2)
    a = served.ok("POST", "/api/cues", {"id": "10", "name": "low", "fade_s": 0})
    set_lamp(served, "bulb", level=0.7)
    served.ok("POST", "/api/cues", {"id": "11", "name": "high", "fade_s": 1.5})
    assert a["lamps"]["bulb"]["level"] == 0.2
    served.ok("POST", "/api/cues/10/go")
    served.wait(lambda s: reported_level(s, "bulb") == pytest.approx(
        round(0.2 * FULL) / FULL, abs=1e-12) and s["cue"] == "10", "cue 10")
    served.ok("POST", "/api/go")  # the next cue: 11, with its 1.5 s fade
    s = served.wait(lambda s: s["fade"] is not None and 0 < s["fade"]["progress"] < 1,
                    "the fade under way")
    assert 0.2 < s["lamps"]["bulb"]["level"] < 0.7
    s = served.wait(lambda s: s["fade"] is None and reported_level(s, "bulb") ==
                    pytest.approx(round(0.7 * FULL) / FULL, abs=1e-12), "the fade's end")
    assert s["cue"] == "11"
    served.ok("POST", "/api/back")
    served.wait(lambda s: s["cue"] == "10" and s["fade"] is None and reported_level(
        s, "bulb") == pytest.approx(round(0.2 * FULL) / FULL, abs=1e-12), "BACK to cue 10")
    data = json.loads((served.tmp / "bulbs.cues.json").read_text())
    cues = {c["id"]: c for c in data["cues"]}
    assert data["version"] == 1 and cues["11"]["fade_s"] == 1.5
    assert cues["11"]["lamps"]["bulb"]["level"] == 0.7 and cues["11"]["name"] == "high"
    code, got = served.request("POST", "/api/cues/99/go")
    assert code == 404 and "no cue '99'" in got["detail"]
    code, got = served.request("POST", "/api/cues", {"fade_s": -1})
    assert code == 400 and "key 'fade_s'" in got["detail"]


def test_blind_edits_a_cue_without_touching_the_rig(served):
    set_lamp(served, "bulb", level=0.3)
    set_lamp(served, "side", level=0.0)
    served.ok("POST", "/api/cues", {"id": "20", "name": "blind me"})
    live = served.idle()
    served.ok("POST", "/api/blind", {"cue": "20"})
    served.ok("POST", "/api/cues/20/lamps/bulb", {"level": 0.9})
    s = served.wait(lambda s: s["blind"] and s["blind"]["targets"]["floor"]["lux"] ==
                    pytest.approx(bulbs_lux(0.9, 0.0), rel=1e-9), "the blind prediction")
    assert s["blind"]["cue"] == "20" and s["blind"]["lamps"]["bulb"]["level"] == 0.9
    assert s["lamps"]["bulb"]["level"] == 0.3  # live unchanged
    assert s["targets"]["floor"]["lux"] == pytest.approx(bulbs_lux(0.3, 0.0), rel=1e-9)
    assert served.idle()["buses"] == live["buses"]  # nothing sent
    assert reported_level(served.state(), "bulb") == pytest.approx(round(0.3 * FULL) / FULL,
                                                                   abs=1e-12)
    code, got = served.request("POST", "/api/cues/20/lamps/bulb", {"level": 0.95})
    assert code == 400 and "outside the patched range" in got["detail"]
    served.ok("POST", "/api/blind", {"cue": None})
    cue = next(c for c in served.ok("GET", "/api/cues")["cues"] if c["id"] == "20")
    assert cue["lamps"]["bulb"]["level"] == 0.9


def test_plan_makes_a_cue_from_an_edited_brief(served):
    assert served.ok("GET", "/api/brief")["wishes"] == {"floor": 55.0}
    got = served.ok("POST", "/api/plan", {"wishes": {"floor": 65.0}, "id": "30"})
    lamps = got["cue"]["lamps"]
    lux = bulbs_lux(lamps["bulb"]["level"], lamps["side"]["level"])
    assert lux == pytest.approx(65.0, rel=0.01), (got, lux)
    code, bad = served.request("POST", "/api/plan", {"wishes": {"floor": -1}})
    assert code == 400 and "target 'floor'" in bad["detail"]


def test_a_websocket_that_goes_away_changes_nothing(served):
    from websockets.sync.client import connect

    before = served.idle()
    level = served.state()["lamps"]["bulb"]["level"]
    ws = served.url.replace("http://", "ws://") + "/ws"
    with connect(ws) as sock:
        first = json.loads(sock.recv(timeout=30))
        assert first["lamps"]["bulb"]["level"] == level
    with connect(ws) as sock:  # and one that drops without a close handshake
        sock.recv(timeout=30)
        sock.socket.close()
    assert served.idle()["buses"] == before["buses"]
    assert served.state()["lamps"]["bulb"]["level"] == level


def test_log_has_what_was_sent_with_times(served):
    # a change of its own (it read the 0.37 of test_fader_reaches_the_device_..., which a
    # run of this test alone or in another order never sent); the worker logs it before
    # it is idle again
    set_lamp(served, "bulb", level=0.33)
    served.idle()
    got = served.ok("GET", "/api/log")
    sent = [e for e in got["entries"] if e["kind"] == "sent"]
    assert sent and all(e["t"].endswith("Z") for e in got["entries"])
    assert any("bulb level 0.3300" in e["message"] for e in sent), sent[-5:]
    later = served.ok("GET", f"/api/log?since={got['seq']}")
    assert later["entries"] == []


def test_token_refusal_and_ctrl_c(tmp_path):
    cfg = tmp_path / "bulbs.toml"
    cfg.write_text(BULBS)
    server = Server([str(cfg), "--token", "sesame"], tmp_path, token="sesame")
    try:
        assert "token required" in server.first_line
        for path in ("/api/state", "/openapi.json", "/api/preview.png"):
            code, got = server.request("GET", path, token="wrong")
            assert code == 401 and "token" in got["detail"], path
        code, _ = server.request("POST", "/api/lamps/bulb", {"level": 0.5}, token="wrong")
        assert code == 401
        status, page = server.request("GET", "/", token="wrong")
        assert status == 200  # the page itself, which asks for the token
        from websockets.exceptions import InvalidStatus
        from websockets.sync.client import connect

        ws = server.url.replace("http://", "ws://") + "/ws"
        with pytest.raises(InvalidStatus) as exc:
            connect(ws, open_timeout=30)
        assert exc.value.response.status_code == 401
        with connect(ws + "?token=sesame", open_timeout=30) as sock:
            assert "lamps" in json.loads(sock.recv(timeout=30))
        server.ok("POST", "/api/lamps/bulb", {"level": 0.45})
        server.wait(lambda s: reported_level(s, "bulb") == pytest.approx(
            round(0.45 * FULL) / FULL, abs=1e-12), "the bulb at 0.45")
    finally:
        code, out, err = server.stop(signal.SIGINT)
    assert code == 0, (out, err)
    assert "the rig keeps its last committed state: bulb level 0.4500" in out
    assert "Traceback" not in err and "Traceback" not in out


def test_token_needed_off_loopback():
    from rig.commands.serve import is_loopback, token_for

    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.0.2.7")
    assert token_for("127.0.0.1", None) == (None, False)
    tok, generated = token_for("0.0.0.0", None)
    assert generated and len(tok) >= 20
    assert token_for("0.0.0.0", "given") == ("given", False)


def test_the_token_from_a_file_or_the_environment_stays_out_of_ps(tmp_path, capsys,
                                                                  monkeypatch):
    """`rig serve --token-file` (first line) and $LAMPRIG_SERVE_TOKEN guard the console as
    --token does, and the token is nowhere in the command line that `ps` shows; bad uses are
    one line, exit 2."""
    from pathlib import Path

    from rig.cli import main

    cfg = tmp_path / "bulbs.toml"
    cfg.write_text(BULBS)
    secret, empty = tmp_path / "token", tmp_path / "empty"
    secret.write_text("from-file-s3cret\nsecond line\n")
    empty.write_text("\n")
    server = Server([str(cfg), "--token-file", str(secret)], tmp_path,
                    token="from-file-s3cret", env={"LAMPRIG_SERVE_TOKEN": "from-env"})
    try:
        assert "token required" in server.first_line
        cmdline = Path(f"/proc/{server.proc.pid}/cmdline").read_bytes()
        assert b"--token-file" in cmdline and b"s3cret" not in cmdline
        for wrong in ("wrong", "from-env"):  # the file wins over the variable
            assert server.request("GET", "/api/state", token=wrong)[0] == 401
        assert server.request("GET", "/api/state")[0] == 200
    finally:
        server.stop(signal.SIGINT)
    (tmp_path / "env").mkdir()
    env_server = Server([str(cfg)], tmp_path / "env", token="from-env",
                        env={"LAMPRIG_SERVE_TOKEN": "from-env"})
    try:
        assert b"from-env" not in Path(f"/proc/{env_server.proc.pid}/cmdline").read_bytes()
        assert env_server.request("GET", "/api/state", token="wrong")[0] == 401
        assert env_server.request("GET", "/api/state")[0] == 200
    finally:
        env_server.stop(signal.SIGINT)
    for extra, words in [
        (["--token", "x", "--token-file", str(secret)], "give one of --token and --token-file"),
        (["--token-file", str(tmp_path / "nope")], "cannot read the token"),
        (["--token-file", str(empty)], "first line is empty"),
    ]:
        assert main(["serve", str(cfg), "--listen", "127.0.0.1:0", *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert words in err and "--token" in err and len(err.splitlines()) == 1, err
    monkeypatch.setenv("LAMPRIG_SERVE_TOKEN", "  ")
    assert main(["serve", str(cfg), "--listen", "127.0.0.1:0"]) == 2
    err = capsys.readouterr().err.strip()
    assert "environment LAMPRIG_SERVE_TOKEN" in err and "must not be empty" in err, err
