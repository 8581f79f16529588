"""The console in a real browser (Playwright driving the system's Chromium) against
`rig serve` on the simulated rig: configs/studio-set.toml with studio.toml's patch, served
with a token. One server and one browser for the module."""

from __future__ import annotations

import hashlib
import os
import shutil
import time

import pytest

from tests.console.serving import REPO, Server, studio_set_rig

#: under pytest-xdist (scripts/test: --dist loadgroup) on one worker: one server, one Chromium
pytestmark = pytest.mark.xdist_group("console.test_browser")

TOKEN = "open-sesame"
FULL = 65535
TIMEOUT_MS = 60_000
SHOT = REPO / "docs" / "console.png"
STATIC = REPO / "rig" / "console" / "static"


def chromium_path() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("console-browser")
    cfg = studio_set_rig(tmp)
    server = Server([str(cfg), "--token", TOKEN, "--truth",
                     str(REPO / "configs" / "studio-truth.toml")], tmp, token=TOKEN)
    server.cfg = cfg
    yield server
    server.stop()


@pytest.fixture(scope="module")
def chromium():
    if chromium_path() is None:
        pytest.skip("no chromium (scripts/test installs it: apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium_path(), args=["--no-sandbox"])
        yield browser
        browser.close()


@pytest.fixture(scope="module")
def console_page(served, chromium):
    """One page for the module (the tests run in order on it)."""
    ctx = chromium.new_context(viewport={"width": 1400, "height": 1100})
    pg = ctx.new_page()
    pg.set_default_timeout(TIMEOUT_MS)
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(f"{served.url}/?token={TOKEN}")
    pg.wait_for_selector("#conn.ok")
    pg.wait_for_selector("#lamp-key input.level")
    yield pg
    ctx.close()
    assert not errors, errors


def predicted(served, lamps):
    """The front door's prediction [lx] per target at the output state ``lamps`` (the API
    state's lamps: their output level, cone and doors): what the page must show."""
    import rig
    from rig.settings import parse_settings

    cfg = getattr(served, "loaded", None) or rig.load(served.cfg)
    served.loaded = cfg
    body = {n: {k: v for k, v in (("level", L["output"]), ("cone_deg", L["cone_deg"]),
                                  ("doors_deg", L["doors_deg"])) if v is not None}
            for n, L in lamps.items()}
    settings = parse_settings({"lamps": body}, "test", cfg.scene)
    return rig.predict(cfg, settings=settings).lux


def shows(pg, selector, text):
    pg.wait_for_function("([s, t]) => { const e = document.querySelector(s); "
                         "return e && e.textContent.includes(t); }", arg=[selector, text])


def device_level(served, lamp):
    r = served.state()["lamps"][lamp]["reported"]
    return None if r is None else r["level"]


def settled(served):
    """The state once the twin has predicted it and every bus is idle."""
    served.idle()
    return served.wait(lambda s: s["twin"]["version"] == s["version"] and
                       not s["twin"]["coarse"], "the twin in full at the current state")


def test_fader_shows_predicted_lux_and_the_device_level(served, console_page):
    page = console_page
    page.locator("#lamp-key input.level").fill("0.3")
    shows(page, "#lamp-key .reported", "device 0.300")
    s = settled(served)
    assert s["lamps"]["key"]["level"] == 0.3
    assert device_level(served, "key") == pytest.approx(round(0.3 * FULL) / FULL, abs=1e-12)
    lux = predicted(served, s["lamps"])
    for name in ("face", "desk", "hair", "cyc-wall"):
        shows(page, f"#target-{name} .lux", f"{lux[name]:.1f}")
    page.locator("#lamp-key input.cone").fill("22")
    shows(page, "#lamp-key .reported", "cone 22.0°")
    # the picture follows: a full preview of the state after the drag
    served.wait(lambda s: s["preview"]["version"] == s["version"] and
                not s["preview"]["coarse"], "a full preview")
    page.wait_for_function("() => +document.getElementById('preview').dataset.version >= 1")


def test_cue_recorded_and_run_with_its_fade(served, console_page):
    page = console_page
    page.locator("#lamp-key input.level").fill("0.2")
    shows(page, "#lamp-key .reported", "device 0.200")
    page.fill("#record-id", "1")
    page.fill("#record-name", "low key")
    page.fill("#record-fade", "0")
    page.click("#record button[type=submit]")
    page.wait_for_selector("#cue-1")
    page.locator("#lamp-key input.level").fill("0.8")
    page.fill("#record-id", "2")
    page.fill("#record-name", "key up")
    page.fill("#record-fade", "2")
    page.click("#record button[type=submit]")
    page.wait_for_selector("#cue-2")
    page.click("#cue-1 button.go")
    shows(page, "#lamp-key .reported", "device 0.200")
    page.click("#cue-2 button.go")
    page.wait_for_function("() => document.body.dataset.fadeSeen === '2'")  # the fade ran
    page.wait_for_selector("#fade", state="hidden")
    shows(page, "#lamp-key .reported", "device 0.800")
    assert served.state()["cue"] == "2"


def test_a_cue_recorded_right_after_a_fader_move_records_the_moved_fader(served, console_page):
    """The record request waits for the fader change sent before it: the fader's request is
    held by the browser until the record was clicked, and the cue still has the new level
    (before, RECORD overtook it and the cue kept the old fader; seen once in CI under load)."""
    page = console_page
    page.locator("#lamp-key input.level").fill("0.3")
    shows(page, "#lamp-key .reported", "device 0.300")
    held = []
    page.route("**/api/lamps/key*", lambda route: held.append(route))
    page.locator("#lamp-key input.level").fill("0.7")
    page.wait_for_function("() => true")  # let the page send (and the route hold) it
    deadline = time.monotonic() + 30
    while not held and time.monotonic() < deadline:
        page.wait_for_timeout(50)
    assert held, "the fader's request was not sent"
    page.fill("#record-id", "7")
    page.fill("#record-name", "after a move")
    page.fill("#record-fade", "0")
    page.click("#record button[type=submit]")
    page.wait_for_timeout(500)  # room for a record request that does not wait
    before = [c["id"] for c in served.ok("GET", "/api/cues")["cues"]]
    for route in held:
        route.continue_()
    page.unroute("**/api/lamps/key*")
    page.wait_for_selector("#cue-7")
    cue = next(c for c in served.ok("GET", "/api/cues")["cues"] if c["id"] == "7")
    assert "7" not in before  # it waited for the fader
    assert cue["lamps"]["key"]["level"] == pytest.approx(0.7)
    assert served.request("DELETE", "/api/cues/7")[0] == 200


def test_blind_edits_a_cue_and_the_rig_stays(served, console_page):
    page = console_page
    page.wait_for_selector("#cue-1")
    live = settled(served)
    before = served.ok("GET", "/api/stats")["buses"]
    page.click("#cue-1 button.blind-edit")
    page.wait_for_selector("#blind-banner", state="visible")
    page.wait_for_selector("#preview-fig .stamp.blind", state="visible")
    page.locator("#lamp-key input.level").fill("0.55")
    served.wait(lambda s: s["blind"]["lamps"]["key"]["level"] == 0.55, "the cue edited")
    s = served.wait(lambda s: s["twin"]["version"] == s["version"], "the blind prediction")
    assert s["lamps"]["key"]["level"] == live["lamps"]["key"]["level"]  # live unchanged
    assert served.ok("GET", "/api/stats")["buses"] == before  # nothing sent
    blind = {n: {**L, "output": L["level"]} for n, L in s["blind"]["lamps"].items()}
    lux = predicted(served, blind)
    shows(page, "#target-face .lux", f"{lux['face']:.1f}")
    shows(page, "#lamps-mode", "BLIND")
    page.click("#live")
    page.wait_for_selector("#blind-banner", state="hidden")
    assert device_level(served, "key") == pytest.approx(
        round(live["lamps"]["key"]["level"] * FULL) / FULL, abs=1e-12)


def test_blackout_and_grand_master(served, console_page):
    page = console_page
    page.locator("#lamp-key input.level").fill("0.6")
    shows(page, "#lamp-key .reported", "device 0.600")
    page.click("#blackout")
    page.wait_for_selector("#blackout.on")
    for lamp in ("key", "back"):
        shows(page, f"#lamp-{lamp} .reported", "device 0.000")
    s = settled(served)
    assert all(L["output"] == 0.0 for L in s["lamps"].values())
    shows(page, "#target-face .lux", f"{predicted(served, s['lamps'])['face']:.1f}")
    page.click("#blackout")
    shows(page, "#lamp-key .reported", "device 0.600")
    page.locator("#gm").fill("0.5")
    shows(page, "#lamp-key .reported", "device 0.300")
    assert served.state()["lamps"]["key"]["level"] == 0.6
    page.locator("#gm").fill("1")
    shows(page, "#lamp-key .reported", "device 0.600")


def test_a_change_in_one_page_appears_in_another(served, chromium, console_page):
    page = console_page
    ctx = chromium.new_context()
    other = ctx.new_page()
    other.set_default_timeout(TIMEOUT_MS)
    other.goto(f"{served.url}/?token={TOKEN}")
    other.wait_for_selector("#conn.ok")
    page.locator("#lamp-cyc input.level").fill("0.9")
    shows(other, "#lamp-cyc .level-value", "0.900")
    shows(other, "#lamp-cyc .reported", "device 0.902")  # 8-bit DMX: 230/255
    ctx.close()


def test_the_page_asks_for_the_token(served, chromium):
    ctx = chromium.new_context()
    pg = ctx.new_page()
    pg.set_default_timeout(TIMEOUT_MS)
    pg.goto(served.url + "/")
    pg.wait_for_selector("#token-dialog[open]")
    assert pg.locator("#lamp-key").count() == 0  # no state without the token
    pg.fill("#token-input", "wrong")
    pg.click("#token-form button")
    shows(pg, "#token-note", "refused")
    pg.wait_for_selector("#token-dialog[open]")
    pg.fill("#token-input", TOKEN)
    pg.click("#token-form button")
    pg.wait_for_selector("#conn.ok")
    pg.wait_for_selector("#lamp-key input.level")
    ctx.close()


def test_park_holds_a_lamp_and_plan_makes_a_cue_from_an_edited_wish(served, console_page):
    page = console_page
    page.locator("#lamp-back input.level").fill("0.4")
    shows(page, "#lamp-back .reported", "device 0.400")
    page.click("#lamp-back button.park")
    shows(page, "#lamp-back .reported", "(parked 0.400)")
    page.locator("#gm").fill("0.5")
    shows(page, "#lamp-key .reported", "device 0.300")  # key 0.6 × 0.5; back held
    assert served.state()["lamps"]["back"]["output"] == 0.4
    page.locator("#gm").fill("1")
    page.click("#lamp-back button.park")
    page.wait_for_function("() => !document.querySelector('#lamp-back .reported')"
                           ".textContent.includes('parked')")
    page.click("#plan-box summary")
    page.fill("#wishes input[data-target=face]", "600")
    page.fill("#plan-name", "planned")
    page.click("#plan")
    shows(page, "#plan-note", "cue ")
    cue = next(c for c in served.ok("GET", "/api/cues")["cues"] if c["name"] == "planned")
    lamps = {n: {"output": L["level"], "cone_deg": L.get("cone_deg"),
                 "doors_deg": L.get("doors_deg")} for n, L in cue["lamps"].items()}
    face = predicted(served, lamps)["face"]
    assert abs(face - 600.0) < abs(face - 800.0), face  # the edited wish, not the brief's
    page.wait_for_selector(f"#cue-{cue['id']}")


def page_hash() -> str:
    h = hashlib.sha256()
    for f in sorted(STATIC.iterdir()):
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:16]


def test_screenshot_of_the_console_is_current(served, console_page, tmp_path):
    page = console_page
    """docs/console.png is this page: made here (LAMPRIG_UPDATE_SCREENSHOT=1 writes it), and
    it records the hash of the page's files, so a changed page with an old picture fails."""
    from PIL import Image, PngImagePlugin

    for lamp, level in (("key", "0.8"), ("fill", "0.6"), ("back", "0.7"), ("cyc", "0.5")):
        page.locator(f"#lamp-{lamp} input.level").fill(level)
    served.wait(lambda s: s["preview"]["version"] == s["version"] and
                not s["preview"]["coarse"], "a full preview")
    page.wait_for_function("() => { const i = document.getElementById('preview'); "
                           "return i.complete && i.naturalWidth >= 640; }")
    page.wait_for_function("() => document.getElementById('log').children.length > 0")
    raw = tmp_path / "console.png"
    page.screenshot(path=str(raw), full_page=True)
    img = Image.open(raw)
    assert img.width == 1400 and img.height > 800
    if os.environ.get("LAMPRIG_UPDATE_SCREENSHOT"):
        meta = PngImagePlugin.PngInfo()
        meta.add_text("page-hash", page_hash())
        meta.add_text("made-by", "tests/console/test_browser.py (LAMPRIG_UPDATE_SCREENSHOT=1)")
        img.convert("RGB").save(SHOT, pnginfo=meta, optimize=True)
    got = Image.open(SHOT).text.get("page-hash") if SHOT.exists() else None
    assert got == page_hash(), ("docs/console.png shows an older page: run LAMPRIG_UPDATE_"
                                "SCREENSHOT=1 pytest tests/console/test_browser.py -k screenshot")
