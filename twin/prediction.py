"""The prediction at a scene's targets from the direct model: illuminance [lx] per target,
channel and lamp, and the luminance [cd/m²] each target's viewer sees.

Notes
-----
The illuminance is the Warn kernel's (:mod:`twin.direct`) summed over the lamps, plus the
ambient term. The luminance toward a target's viewer is the Hearn & Baker model of
:mod:`twin.reflect` with the target's material:

    L_v = (1/π) [k_a ⊙ E_a + Σ_l rgb_l (k_d E_l + k_s E⊥_l s_l)]

with E_l the lamp's illuminance on the target, E⊥_l its illuminance at normal incidence and
s_l the Blinn or Phong lobe; a viewer behind the surface sees 0. The fidelity levels with
shadows and bounce light (:mod:`twin.fidelity`) give the same :class:`Prediction`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.direct import LampPack, ambient_rgb, pack_lamps, target_arrays, unit_contributions
from twin.reflect import blinn_specular, phong_specular
from twin.scene import Scene
from twin.vec import dot, unit


@dataclass(frozen=True)
class Prediction:
    """What the rig produces at the targets.

    ``lux`` (T,) illuminance [lx]; ``rgb`` (T, 3) illuminance per linear RGB channel [lx];
    ``per_lamp`` (T, L) each lamp's illuminance [lx] at its current output;
    ``ambient_lux`` [lx]; ``luminance`` (T, 3) reflected luminance [cd/m²] seen from each
    target's viewer (NaN rows for targets without one); ``lux_err`` (T,) standard error [lx]
    of sampled estimates (0 for the deterministic direct model).
    """

    target_names: tuple[str, ...]
    lamp_names: tuple[str, ...]
    lux: np.ndarray
    rgb: np.ndarray
    per_lamp: np.ndarray
    ambient_lux: float
    luminance: np.ndarray
    lux_err: np.ndarray
    fidelity: str = "direct"


def predict(scene: Scene) -> Prediction:
    """Illuminance [lx] at every target of ``scene`` from the direct Warn model (no occlusion)."""
    pack = pack_lamps(scene.lamps)
    pts, nrm = target_arrays(scene.targets)
    unit_e = unit_contributions(pts, nrm, pack)
    per_lamp = unit_e * pack.output
    amb = ambient_rgb(scene)
    rgb = per_lamp @ pack.rgb + amb
    lux = per_lamp.sum(axis=1) + scene.ambient_lux
    lum = target_luminance(scene, pack, per_lamp, amb)
    return Prediction(
        target_names=tuple(t.name for t in scene.targets),
        lamp_names=tuple(lp.name for lp in scene.lamps),
        lux=lux, rgb=rgb, per_lamp=per_lamp, ambient_lux=scene.ambient_lux,
        luminance=lum, lux_err=np.zeros(len(scene.targets)),
    )


def target_luminance(scene: Scene, pack: LampPack, per_lamp: np.ndarray,
                     amb_rgb: np.ndarray) -> np.ndarray:
    """Reflected luminance [cd/m²] (T, 3) toward each target's viewer; NaN where none.

    ``per_lamp`` (T, L) illuminance of each lamp [lx]; ``amb_rgb`` ambient illuminance [lx].
    Only targets with a viewer cost any work; a viewer behind the surface sees 0.
    """
    n_t = len(scene.targets)
    out = np.full((n_t, 3), np.nan)
    idx = [i for i, t in enumerate(scene.targets) if t.viewer is not None]
    if not idx:
        return out
    targets = [scene.targets[i] for i in idx]
    pts, nrm = target_arrays(targets)
    view = unit(np.array([t.viewer for t in targets], float) - pts)
    e_rgb = per_lamp[idx][:, :, None] * pack.rgb[None]  # (V, L, 3)
    kd = np.array([t.material.k_d for t in targets])
    ka = np.array([t.material.k_a for t in targets])
    lum = ka * amb_rgb + np.einsum("vlc,vc->vc", e_rgb, kd)
    ks = np.array([t.material.k_s for t in targets])
    if np.any(ks > 0) and pack.n:
        e_perp = unit_contributions(pts, None, pack) * pack.output  # (V, L)
        to_lamp = unit(pack.pos[None] - pts[:, None], fallback=-pack.frame[None, :, 2, :])
        ns = np.array([t.material.n_s for t in targets])[:, None]
        n3, v3 = nrm[:, None, :], view[:, None, :]
        blinn = blinn_specular(n3, to_lamp, v3, ns)
        phong = phong_specular(n3, to_lamp, v3, ns)
        use_phong = np.array([t.material.specular == "phong" for t in targets])[:, None]
        spec = np.where(use_phong, phong, blinn) * ks[:, None]  # (V, L)
        lum = lum + np.einsum("vl,vl,lc->vc", spec, e_perp, pack.rgb)
    lum = lum / np.pi
    lum = np.where((dot(nrm, view) > 0)[:, None], lum, 0.0)
    out[idx] = lum
    return out
