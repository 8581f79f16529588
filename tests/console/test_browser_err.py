"""The console page shows a sampled prediction's error bar: "± N lx" (the state's
``lux_err``) beside each target's lux, in a real browser (Playwright driving the system's
Chromium) against `rig serve configs/cyc-room.toml` (bounce fidelity, no patch: the twin
only). One server and one browser for the module."""

from __future__ import annotations

import pytest

from tests.console.serving import REPO, Server
from tests.console.test_browser import TIMEOUT_MS, chromium_path

pytestmark = pytest.mark.xdist_group("console.test_browser")

CYC = REPO / "configs" / "cyc-room.toml"


def err_text(e: float) -> str:
    """Two significant digits, as a lighting calculation states a ± (written here apart
    from the page's code): 2.13 → '2.1', 0.676 → '0.68', 2.0 → '2.0', 14.2 → '14'."""
    return f"{e:.0f}" if e >= 100 else f"{e:#.2g}".rstrip(".")


@pytest.fixture(scope="module")
def bounce_page(tmp_path_factory):
    if chromium_path() is None:
        pytest.skip("no chromium (scripts/test installs it: apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    tmp = tmp_path_factory.mktemp("console-err")
    server = Server([str(CYC), "--cues", str(tmp / "cues.json")], tmp)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium_path(), args=["--no-sandbox"])
            pg = browser.new_page()
            pg.set_default_timeout(TIMEOUT_MS)
            errors: list[str] = []
            pg.on("pageerror", lambda e: errors.append(str(e)))
            pg.goto(server.url + "/")
            pg.wait_for_selector("#conn.ok")
            yield server, pg
            browser.close()
            assert not errors, errors
    finally:
        server.stop()


def test_targets_show_lux_err_beside_the_lux(bounce_page):
    server, pg = bounce_page
    s = server.wait(lambda s: s["twin"]["version"] == s["version"] and not s["twin"]["coarse"]
                    and all(t["lux_err"] for t in s["targets"].values()),
                    "the full bounce prediction with its lux_err")
    assert s["twin"]["fidelity"] == "bounce"
    assert len(s["targets"]) == 4
    for name, t in s["targets"].items():
        want = f"{t['lux']:.1f} ± {err_text(t['lux_err'])} lx"
        pg.wait_for_function("([s, t]) => { const e = document.querySelector(s); "
                             "return e && e.textContent === t; }",
                             arg=[f"#target-{name} .lux", want])


def test_no_error_bar_where_the_prediction_is_exact(bounce_page):
    """lux_err 0 (direct, shadows), missing or null: the lux alone; large and tiny ones."""
    _, pg = bounce_page
    got = pg.evaluate("[0, null, undefined, 1234.4, 0.0004, 0.676, 2].map(errText)")
    assert got[:3] == ["", "", ""]
    assert [g.replace('<span class="err">', "").replace("</span>", "") for g in got[3:]] == [
        " ± 1234 lx", " ± <0.001 lx", " ± 0.68 lx", " ± 2.0 lx"]


def test_blind_shows_the_cues_own_error_bar(bounce_page):
    """In blind the row is the cue's prediction: its lux and its own lux_err."""
    server, pg = bounce_page
    cue = server.ok("POST", "/api/cues", {"id": "7", "name": "dim the left softbox"})
    server.ok("POST", f"/api/cues/{cue['id']}/lamps/softbox-left", {"level": 0.2})
    server.ok("POST", "/api/blind", {"cue": cue["id"]})
    try:
        s = server.wait(lambda s: s["blind"] and s["twin"]["version"] == s["version"]
                        and not s["twin"]["coarse"]
                        and all(t["lux_err"] for t in s["blind"]["targets"].values()),
                        "the blind cue's full prediction")
        live, blind = s["targets"], s["blind"]["targets"]
        assert any(blind[n]["lux"] < live[n]["lux"] for n in blind)  # the left softbox dimmed
        for name, t in blind.items():
            want = f"{t['lux']:.1f} ± {err_text(t['lux_err'])} lx"
            pg.wait_for_function("([s, t]) => { const e = document.querySelector(s); "
                                 "return e && e.textContent === t; }",
                                 arg=[f"#target-{name} .lux", want])
    finally:
        server.ok("POST", "/api/blind", {"cue": None})
