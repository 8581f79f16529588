"""Ray-traced previews: the twin's full model seen through a camera, in luminance [cd/m²].

Notes
-----
Every pixel's ray (:mod:`twin.render.camera`) is intersected with the set by Embree. At the first
surface x, with V the direction back to the eye and N the (smooth) normal on V's side, the
reflected luminance is the Hearn & Baker model in photometric units (:mod:`twin.reflect`):

    L = (1/π) [ρ ⊙ E_a + Σ_l rgb_l ⊙ T_l E⊥_l (ρ max(N·L_l, 0) + k_s s_l)]

with ρ = k_d the surface's diffuse reflectance (RGB; k_a = k_d for set surfaces), E_a the
ambient illuminance (RGB; at the bounce level plus the indirect illuminance), E⊥_l the
lamp's illuminance at normal incidence from the Warn kernel of :mod:`twin.direct`
(concentration, cone, flaps, doors, attenuation or 1/(d² + r²), dimmer output),
rgb_l its unit-luminance colour, T_l the RGB visibility at the chosen fidelity level
(1; hard shadows through gels by :mod:`twin.shadows`; the sampled disc of
:mod:`twin.sampling`) and s_l the specular lobe (N·H)^n_s (Blinn) or (V·R)^n_s (Phong), lit
and viewed from the front only. A one-sided surface seen from behind reflects nothing.

Transparency: where the surface has a transmittance k_t > 0 the ray continues and the pixel
gets L(x) + k_t ⊙ L(behind) — the Hearn & Baker blend I = (1 − k_t) I_refl + k_t I_trans with
the (1 − k_t) already inside ρ (ρ + k_t ≤ 1 is enforced). A surface of refractive index
η ≠ 1 is an interface of a solid: entering from its front the ray bends by Snell's law
(η_i = 1, η_t = η), leaving from behind η_i = η, η_t = 1, and beyond the critical angle it
is totally internally reflected, keeping the k_t share (:func:`twin.reflect.refract`).
Surfaces of η = 1 (gels, diffusion frames) pass the ray straight. No Fresnel term.

Normals: the corner normals of each face average the area-weighted normals of the faces
around the corner that lie within ``crease_deg`` of it (smooth spheres, sharp boxes), and are
interpolated with the hit's barycentrics (Phong shading); the geometric normal sets the
side and the shadow rays' offset, which scales with the scene (:func:`twin.shadows.ray_offset`).

Bounce: the indirect illuminance (:func:`twin.bounce.indirect`) is computed at every
``bounce_stride``-th pixel of the first hits and interpolated to the others with bilinear
weights restricted to lattice points on the same surface (normals within 25°, depth within
5 %); pixels without such a neighbour are gathered themselves. Indirect light is smooth, so
this costs 1/stride² of a per-pixel gather.

The luminance image is tone-mapped by :mod:`twin.render.tonemap` (the luminance shown as white is
stated). The work runs in chunks of pixels on two threads (Embree and numpy release the GIL;
numpy keeps it through 2-D fancy indexing, so gathers use ``np.take`` and scatters go column
by column). Per chunk: one Warn-kernel call for every hit and lamp; per lamp, 1-D passes over
the pairs it lights, one float32 OCCLUDED query straight to the Embree adapter against every
face (segments it finds blocked are asked again against the opaque faces, and only the rest
step through gels), and the diffuse and specular terms stored in (L, P) tables that one
matrix product turns into RGB. Rays that pass glass or a gel are followed for all chunks
together after the camera layer.

Compiled path (twin/_native/shade.c, used when it is built and the caster is Embree; the
numpy path above stays the reference and renders everything else): per chunk of up to
16384 camera rays (smaller toward the end, so both threads finish together), one C pass
makes the rays (float64, and the float32 copies re-centred on the
set that Embree takes), embreex's ``run`` intersects them on the chunk's own thread, one
pass turns the hits into points, viewer-side normals and face flags, and one pass over the
lamps and hits finds every lit pair (N·L > 0 first, then E⊥ from the Warn kernel of
twin/_native/warn_kernel.h), its diffuse term E⊥ max(N·L, 0), its specular term and its
float32 shadow ray, built as :func:`twin.raycast.base.segment_rays` builds it. One OCCLUDED
query answers every hard pair; a blocked ray whose segment meets a transmissive face's box
(a cone test per lamp and box, then the slab test) steps through the set from hit to hit
for its RGB transmission; disc lamps at the soft level go to
:func:`twin.sampling.soft_transmission`; one pass adds ρ ⊙ (E_a + Σ w_l rgb_l) + Σ spec_l
rgb_l (over π, times the ray's weight) into the image; rays that pass glass or a gel go on
in the same chunk (on its thread). The set's Embree scenes and corner normals are kept per
mesh (its arrays are read-only) for the next render of the same set, the lamp pack for the
last few rigs, and the worker threads for the process.
"""

from twin.render.camera import Camera, pixel_rays, project
from twin.render.context import corner_normals
from twin.render.options import LEVELS, PATHS, RenderOptions, RenderResult
from twin.render.preview import render

__all__ = ["LEVELS", "PATHS", "Camera", "RenderOptions", "RenderResult", "corner_normals",
           "pixel_rays", "project", "render"]
