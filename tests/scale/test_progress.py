"""The map's progress bar: points done of the total, the rate and the time left."""

from __future__ import annotations

import io
import re

from rig.progress import Progress


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_bar_shows_points_done_the_rate_and_the_time_left():
    out = Tty()
    bar = Progress("map floor", stream=out, delay_s=0.0, min_interval_s=0.0, unit="points")
    bar.t0 -= 10.0  # ten seconds in
    bar.update(2500, 10000)
    text = out.getvalue()
    assert "2500/10000 points" in text and "25%" in text
    rate = float(re.search(r"points, ([0-9.e+]+)/s", text).group(1))
    assert 240 < rate < 260  # 2500 points in ~10 s
    left = float(re.search(r"~([0-9]+) s left", text).group(1))
    assert 29 <= left <= 31  # 7500 more at 250/s
