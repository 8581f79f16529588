"""Named numerical tolerances of the geometry, shadow, sampling and bounce code (one place).

Notes
-----
Ray offsets scale with the scene: an offset is ``RAY_OFFSET_REL`` times the scene's size
(the diagonal of the box holding the set, the lamps and the targets), so the same set in
millimetres and in kilometres casts the same shadows. Embree works in float32 (relative
precision 6e-8); the Embree adapter re-centres coordinates on the scene so positions are
small relative to the offset, which is about 170 float32 ulps of the scene size.
"""

from __future__ import annotations

#: ray start/end offset as a fraction of the scene size [1]
RAY_OFFSET_REL = 1e-5
#: a triangle whose area is below this fraction of (scene size)² is degenerate [1]
DEGENERATE_AREA_REL = 1e-14
#: Möller–Trumbore: |det| below this fraction of |e1|·|e2| is a ray parallel to the triangle
PARALLEL_REL = 1e-12
#: hits of the numpy reference caster may reach this far outside the triangle (barycentric) [1]
BARY_SLACK = 1e-12
#: transmissive surfaces stepped through per shadow ray before giving up (then: blocked)
MAX_TRANSMISSIVE_HITS = 32
#: throughput below which a bounce path stops [1]
PATH_CUTOFF = 1e-6
#: test tolerances shared by the geometry tests: deterministic exact references [1]
EXACT_REL = 1e-9
#: float32-bounded comparisons (Embree) [1]
F32_REL = 1e-5
#: stochastic tests accept |mean − exact| ≤ SIGMAS · standard error
SIGMAS = 4.0
