"""The linear map the planner works with: illuminance [lx] at probes per unit lamp output.

A *probe* is a target measured one way: on its own surface ("normal") or cylindrically
("cylindrical": the mean vertical illuminance over all horizontal directions). Illuminance is
linear in each lamp's relative output o_l, E = A(θ) o + E_ambient, with A (P, L) [lx] per unit
output depending on the lamps' geometry θ (cone, doors, flaps). All of the planner's light
calculation goes through :func:`lamp_columns`, so a later fidelity level (occlusion,
interreflection) needs one change there.

Notes
-----
Cylindrical illuminance of a point lit by a point lamp at elevation α and distance d:
the vertical illuminance on a plane of horizontal normal n(φ) is E⊥ cos α max(0, cos(φ − φ_l)),
whose mean over φ is E⊥ cos α / π. It equals (1/π) × the vertical illuminance on the plane
facing the lamp horizontally, which is what is computed here, exactly (no quadrature in φ).
Reference: EN 12464-1 (cylindrical illuminance E_z); CIE S 008.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from twin.illuminance import pack_lamps, unit_contributions
from twin.scene import Lamp
from twin.vec import unit


@dataclass(frozen=True)
class Probes:
    """Where illuminance is wished: ``points`` (P, 3) [m], ``normals`` (P, 3) unit (used for
    "normal" probes), ``cylindrical`` (P,) bool, ``ambient`` (P,) [lx], ``keys`` (P,) of
    (target name, measure)."""

    points: np.ndarray
    normals: np.ndarray
    cylindrical: np.ndarray
    ambient: np.ndarray
    keys: tuple[tuple[str, str], ...]

    @property
    def n(self) -> int:
        return len(self.keys)

    def index(self, target: str, measure: str) -> int:
        return self.keys.index((target, measure))


def lamp_columns(variants: list[Lamp], probes: Probes, fidelity: str | None = None,
                 ) -> np.ndarray:
    """Illuminance [lx] per unit output at every probe of each of ``variants`` (P, V).

    ``variants`` are versions of one lamp (same position, other cone/doors/flaps), e.g. for
    finite differences. ``fidelity`` is reserved for the geometry levels; only the direct,
    unoccluded model (None or "direct") is used now.
    """
    if fidelity not in (None, "direct"):
        raise ValueError(f"planner fidelity '{fidelity}' is not available (only 'direct')")
    pack = pack_lamps(variants)
    out = np.zeros((probes.n, len(variants)))
    cyl = probes.cylindrical
    flat = ~cyl
    if flat.any():
        out[flat] = unit_contributions(probes.points[flat], probes.normals[flat], pack)
    if cyl.any():
        pts = probes.points[cyl]
        toward = np.asarray(variants[0].position, float) - pts
        toward[:, 2] = 0.0
        out[cyl] = unit_contributions(pts, unit(toward), pack) / np.pi
    return out


def contribution_matrix(lamps: list[Lamp] | tuple[Lamp, ...], probes: Probes,
                        fidelity: str | None = None) -> np.ndarray:
    """A (P, L): illuminance [lx] at each probe per unit output of each lamp."""
    cols = map_lamps(lambda lp: lamp_columns([lp], probes, fidelity)[:, 0], list(lamps))
    return np.stack(cols, axis=1) if cols else np.zeros((probes.n, 0))


def map_lamps(fn, items: list) -> list:
    """``fn`` over ``items`` on both cores (numpy releases the GIL); order kept."""
    workers = min(len(items), os.cpu_count() or 1, 4)
    if workers <= 1:
        return [fn(x) for x in items]
    with ThreadPoolExecutor(workers) as ex:
        return list(ex.map(fn, items))
