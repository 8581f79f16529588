"""The brief of a console's Plan: the config's, or with lux wishes edited in the page."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from rig.config import Config
from rig.errors import ConfigError
from twin.plan.brief import Brief, LuxWish


def wishes_of(cfg: Config) -> dict[str, float | None]:
    """Target → the lux wished of it in the brief (None: no lux wish)."""
    got: dict[str, float | None] = {t.name: None for t in cfg.scene.targets}
    for w in cfg.brief.wishes:
        if isinstance(w, LuxWish):
            got[w.target] = w.lux
    return got


def edited_brief(cfg: Config, wishes: Any, where: str) -> Brief:
    """The config's brief with the lux wish of each target in ``wishes`` (target → lux
    [lx], or None to drop it) replaced or added; ConfigError naming the target if a wish
    is not a lux value >= 0 or names no target."""
    brief = cfg.brief
    if wishes is None:
        return brief
    if not isinstance(wishes, dict):
        raise ConfigError("must be an object target → lux", file=where, key="wishes")
    names = {t.name for t in cfg.scene.targets}
    for name, lux in wishes.items():
        if name not in names:
            raise ConfigError("no target of this name in the config", file=where,
                              where=f"target '{name}'", key="wishes")
        if lux is not None and (isinstance(lux, bool) or not isinstance(lux, int | float)
                                or not math.isfinite(lux) or lux < 0):
            raise ConfigError(f"must be an illuminance >= 0 [lx], got {lux!r}", file=where,
                              where=f"target '{name}'", key="wishes")
    kept = [w for w in brief.wishes if not (isinstance(w, LuxWish) and w.target in wishes)]
    old = {w.target: w for w in brief.wishes if isinstance(w, LuxWish)}
    for name, lux in wishes.items():
        if lux is not None:
            base = old.get(name, LuxWish(name, float(lux)))
            kept.append(replace(base, lux=float(lux)))
    return replace(brief, wishes=tuple(kept))
