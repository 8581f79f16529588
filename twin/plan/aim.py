"""Moving lights in the planner: a lamp's column as a function of pan, tilt and cone.

For a lamp whose aim the planner moves, the light at a probe is its isotropic light (the
lamp with concentration 0 and no cone: distance, the probe's cosine, attenuation,
visibility, which do not depend on the aim) times the Warn factor cos^c ψ about the aim and
the cone factor S((δ − ψ)/w), ψ the angle between the aim a(p, t) (:mod:`twin.yoke`) and the
unit vector u from the lamp to the probe. Exact derivatives (Notes) make pan and tilt
geometric knobs like doors and cones (:mod:`twin.plan.search`).

Notes
-----
cos ψ = u · a;  ∂cos ψ/∂θ = u · ∂a/∂θ (θ = pan or tilt);
∂(cos^c ψ)/∂θ = c cos^(c−1) ψ · ∂cos ψ/∂θ (0 where cos ψ ≤ 0);
∂S/∂θ = S'((δ − ψ)/w)/w · (∂cos ψ/∂θ)/sin ψ;  ∂S/∂δ = S'((δ − ψ)/w)/w;  S' = 6s(1 − s).
Hard cones (w = 0) are searched softened, as everywhere in the planner. The Warn factor is
exact for a point lamp; a disc lamp (radius_m > 0) is searched as a point at its centre and
predicted exactly afterwards. A photometric lamp (a table, IES tilt data) is isotropic in
the base and its table and tilt factor at the aim, T(a), multiply the column
(:mod:`twin.photometry.aiming`, derivatives by central differences of T on the sphere).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from twin import yoke as yk
from twin.photometry.aiming import bare_lamp, has_aimed_terms, table_term, table_term_derivatives
from twin.plan.matrix import Probes, lamp_columns
from twin.scene import Lamp


def iso_view(lamp: Lamp, probes: Probes) -> tuple[np.ndarray, np.ndarray]:
    """(base (P,) [lx per unit output] of the lamp made isotropic and uncut, u (P, 3) unit
    vectors from the lamp to the probes)."""
    iso = replace(lamp, concentration=0.0, cone=None, cone_soft=0.0, doors=None, flaps=None)
    if has_aimed_terms(lamp):  # a table or tilt data turn with the aim: aimed_column's T
        iso = bare_lamp(iso)
    base = lamp_columns([iso], probes)[:, 0]
    d = probes.points - np.asarray(lamp.position, float)
    r = np.linalg.norm(d, axis=1)
    return base, d / np.where(r > 0, r, 1.0)[:, None]


def aimed_column(lamp: Lamp, base: np.ndarray, u: np.ndarray, yoke: yk.Yoke, pan: float,
                 tilt: float, cone: float | None, soft: float, grad: bool = False,
                 ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The column (P,) at (pan, tilt [rad], cone half-angle [rad] or None) and, with
    ``grad``, its derivatives {"pan", "tilt", "cone"} (P,)."""
    a = yk.aim(yoke, pan, tilt)
    cpsi = np.clip(u @ a, -1.0, 1.0)
    c = float(lamp.concentration)
    pos = cpsi > 0.0
    warn = np.where(pos, np.power(np.where(pos, cpsi, 1.0), c), 0.0) if c > 0 else \
        np.ones_like(cpsi)
    cut, dcut = np.ones_like(cpsi), np.zeros_like(cpsi)
    if cone is not None:
        psi = np.arccos(cpsi)
        if soft > 0:
            s = np.clip((cone - psi) / soft, 0.0, 1.0)
            cut = s * s * (3.0 - 2.0 * s)
            inside = (s > 0.0) & (s < 1.0)
            dcut = np.where(inside, 6.0 * s * (1.0 - s) / soft, 0.0)  # ∂S/∂δ
        else:
            cut = (psi <= cone).astype(float)
    col = base * warn * cut
    table = has_aimed_terms(lamp)
    if table:  # a photometric lamp: its table (and tilt factor) at this aim, T (P,)
        shape = col
        t = table_term(lamp, u, a)
        col = shape * t
    if not grad:
        return col, {}
    dwarn = np.where(pos, c * np.power(np.where(pos, cpsi, 1.0), c - 1.0), 0.0) if c > 0 \
        else np.zeros_like(cpsi)
    spsi = np.sqrt(np.maximum(1.0 - cpsi * cpsi, 1e-300))
    out: dict[str, np.ndarray] = {}
    das = yk.aim_derivatives(yoke, pan, tilt)
    for key, da in zip(("pan", "tilt"), das, strict=True):
        dc = u @ da
        out[key] = base * (dwarn * dc * cut + warn * dcut * dc / spsi)
    out["cone"] = base * warn * dcut
    if table:  # the product rule with T and its aim derivatives (twin.photometry.aiming)
        dts = table_term_derivatives(lamp, u, a, das)
        for key, dt in zip(("pan", "tilt"), dts, strict=True):
            out[key] = out[key] * t + shape * dt
        out["cone"] = out["cone"] * t
    return col, out


def aim_start(lamp: Lamp, yoke: yk.Yoke, points: np.ndarray) -> tuple[float, float] | None:
    """Yoke angles (pan, tilt) [rad] that aim ``lamp`` at the centroid of the probe
    ``points`` (P, 3) [m]: a start of the search from which the probes are lit (a moving
    light aimed away from every probe has no gradient to follow); None when the centroid
    is at the lamp or out of the yoke's reach."""
    d = np.mean(np.asarray(points, float), axis=0) - np.asarray(lamp.position, float)
    n = float(np.linalg.norm(d))
    if not n > 0:
        return None
    return yk.angles(yoke, d / n)
