"""Benchmark: `rig serve` in a real browser (Playwright, the system's Chromium) on
configs/studio-set.toml patched as configs/studio.toml, on the simulated rig.

1. Fader → lux: in the page, a fader's input event is dispatched and the time is taken
   until the targets table shows the twin's lux for that fader value (the state pushed over
   the WebSocket with the twin at the state's version). Baseline, interleaved in the same
   run: a bare GET /api/state from the page (the floor of any round trip through the
   server). Goal: median ≤ 100 ms.
2. Preview fps while dragging: 30 input events/s for DRAG_S seconds; the preview images
   the page loads per second. Goal ≥ 5.
3. Sweep: 30 events/s for SWEEP_S seconds (60 by default; a triangle 0 → 1 → 0); then the
   time until every bus is idle (the backlog) and whether the device's final level is the
   fader's final level (the 16-bit word of it).

Run: python benchmarks/console.py [--trials 40] [--sweep 60] [--drag 5]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rig.report import table  # noqa: E402
from tests.console.serving import Server, studio_set_rig  # noqa: E402

FULL = 65535

# resolves with the ms from the input event to the page showing the twin's lux for it
FADER_JS = """async (v) => {
  const el = document.querySelector('#lamp-key input.level');
  const cell = () => document.querySelector('#target-face .lux');
  const t0 = performance.now();
  el.value = v; el.dispatchEvent(new Event('input'));
  return await new Promise((resolve) => {
    const check = () => {
      const s = state;
      if (s && s.lamps.key.level === v && s.twin.version === s.version &&
          cell().textContent === s.targets.face.lux.toFixed(1)) {
        obs.disconnect(); resolve(performance.now() - t0); return true; }
      return false; };
    const obs = new MutationObserver(check);
    obs.observe(document.querySelector('#targets tbody'), {childList: true, subtree: true});
    check();
  });
}"""
BASE_JS = """async () => { const t0 = performance.now();
  await (await fetch('/api/state')).json(); return performance.now() - t0; }"""
# drives the key fader at `rate` events/s for `secs` s, a triangle 0 → 1 → 0; returns the
# last value sent, the events sent and the preview images loaded meanwhile
DRIVE_JS = """async ([rate, secs, period]) => {
  const el = document.querySelector('#lamp-key input.level');
  const img = document.getElementById('preview');
  let frames = 0; const onload = () => frames++; img.addEventListener('load', onload);
  const n = Math.round(rate * secs); let last = 0;
  const t0 = performance.now();
  for (let k = 1; k <= n; k++) {
    const ph = (k / (rate * period)) % 1;
    last = Math.round(1000 * (ph < 0.5 ? 2 * ph : 2 - 2 * ph)) / 1000;
    el.value = last; el.dispatchEvent(new Event('input'));
    const wait = t0 + k * 1000 / rate - performance.now();
    if (wait > 0) await new Promise((r) => setTimeout(r, wait));
  }
  img.removeEventListener('load', onload);
  return {last, sent: n, frames, seconds: (performance.now() - t0) / 1000};
}"""


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=40)
    ap.add_argument("--sweep", type=float, default=60.0, help="sweep length [s]")
    ap.add_argument("--drag", type=float, default=5.0, help="drag for the fps [s]")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        server = Server([str(studio_set_rig(tmp))], tmp)
        try:
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=shutil.which("chromium"),
                                            args=["--no-sandbox"])
                page = browser.new_page(viewport={"width": 1400, "height": 1100})
                page.set_default_timeout(120_000)
                page.goto(server.url + "/")
                page.wait_for_selector("#conn.ok")
                rows = measure(page, server, args)
                browser.close()
        finally:
            server.stop()
    print(table(["measure", "value", "goal"], rows, "lll"))
    return 0


def measure(page, server: Server, args: argparse.Namespace) -> list[list[str]]:
    lat, base = [], []
    for k in range(args.trials):  # interleaved: fader, baseline, fader, ...
        lat.append(page.evaluate(FADER_JS, 0.3 if k % 2 else 0.6))
        base.append(page.evaluate(BASE_JS))
    med, b = statistics.median(lat), statistics.median(base)
    f0 = server.ok("GET", "/api/stats")["frames"]
    drag = page.evaluate(DRIVE_JS, [30, args.drag, 2.0])
    fps = drag["frames"] / drag["seconds"]
    made = (server.ok("GET", "/api/stats")["frames"] - f0) / drag["seconds"]
    server.idle()
    before = server.ok("GET", "/api/stats")["buses"]["sim"]
    sweep = page.evaluate(DRIVE_JS, [30, args.sweep, 10.0])
    t0 = time.monotonic()
    stats = server.idle()["buses"]["sim"]
    backlog = time.monotonic() - t0
    want = round(sweep["last"] * FULL) / FULL
    s = server.wait(lambda s: s["lamps"]["key"]["reported"]["level"] == want, "final level")
    got = s["lamps"]["key"]["reported"]["level"]
    return [["fader → target lux on the page, median [ms]", f"{med:.1f}", "≤ 100"],
            ["  p90 [ms]", f"{sorted(lat)[int(0.9 * len(lat))]:.1f}", ""],
            ["baseline GET /api/state from the page, median [ms]", f"{b:.1f}", ""],
            ["  ratio fader / baseline", f"{med / b:.1f}", ""],
            [f"preview frames/s while dragging ({args.drag:g} s at 30/s)", f"{fps:.1f}", "≥ 5"],
            ["  previews the server rendered per second meanwhile", f"{made:.1f}", ""],
            [f"sweep: events sent in {sweep['seconds']:.1f} s", str(sweep["sent"]), ""],
            ["  requests the server took / applies sent",
             f"{stats['asked'] - before['asked']} / {stats['applies'] - before['applies']}", ""],
            ["  backlog after the last event [s]", f"{backlog:.2f}", "≈ 0"],
            ["  device final level = fader final level",
             f"{got:.6f} = {want:.6f}: {got == want}", "True"]]


if __name__ == "__main__":
    sys.exit(main())
