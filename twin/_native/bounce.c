/* The bounce gather's path kernels (twin/bounce_native.py drives them; they trace their rays
 * in Embree themselves, embree_direct.h, or prepare and consume embreex's ray arrays).
 *
 * The numpy reference (twin/bounce.py: _meet, _onward; twin/paths.py) makes a dozen passes
 * over (M, 3) arrays per bounce, each a gather or scatter through the alive paths' indices.
 * Here each stage is one pass per path, in numpy's order of operations (IEEE, no
 * -ffast-math, no FMA contraction under -std=c11): the float32 rays of the alive paths,
 * the vertices where they meet a surface, the accumulation of each vertex's light, and the
 * next direction with its random numbers drawn from the path's own stream (the SplitMix64
 * chain of twin/streams.py, the same numbers as numpy). One step is not numpy's: the
 * concentric map's cos and sin are polynomials on [-pi/4, pi/4] (disc_point2), within 1 ulp
 * of libm's, so a direction differs from numpy's by ~1e-16 (a receiver's light by a few
 * 1e-16; tests/scale/test_bounce_native.py). Every function releases the GIL.
 *
 *   start_rays(p, nr, rcv, sidx, sob, shift, eps, o, d)
 *       twin.paths.start_paths's first segments: receivers p, nr (N, 3) f64, each path's
 *       receiver rcv and sample sidx (P,) int64, the Sobol points sob (S, 2) and each
 *       receiver's Cranley–Patterson shift (N, 2): d = the cosine direction about nr of
 *       (sob + shift) mod 1 (batch_dirs), o = p + eps nr, (P, 3) f64.
 *
 *   disc_points(uv, xy)
 *       the concentric disc points xy (N, 2) f64 of uv (N, 2) in [0, 1)^2 as the directions
 *       use them (twin.sampling.concentric_disc, sin and cos by polynomials: disc_point).
 *
 *   cast_rays(o, d, alive, center, o32, d32)
 *       o, d (P, 3) f64, alive (M,) int64, center (3,) f64; o32, d32 (M, 3) f32:
 *       o32 = f32(o[alive] - center), d32 = f32(d[alive]).
 *
 *   meet(o, d, alive, prim, tfar, face_normals, two_sided, idx, x, ns, code) -> m
 *       prim (M,) int32 from embreex INTERSECT (< 0: missed), tfar (M,) f32; per face
 *       face_normals (F, 3) f64, two_sided (F,) uint8. Writes the m paths that met a
 *       surface, in order: idx (their path indices), x = o + t d, ns the normal of the side
 *       met and code (int32) the face, or −1 − face on the back of a one-sided face (ρ = 0
 *       there): the vertex's ρ and k_t come from the per-face tables through it.
 *
 *   gather(idx, beta, code, refl, e, acc, rcv, sums)
 *       add = beta[idx] rho e (M, 3) (rho from code and refl (F, 3)): acc[idx] += add and
 *       sums[rcv[idx]] += add, in order.
 *
 *   onward(idx, x, ns, code, refl, trans, roulette, state, sidx, j, eps, cutoff, beta, o, d,
 *          alive, rcv) -> n
 *       the numpy _onward for the m vertices of bounce j (the incoming directions still in
 *       d; roulette (n_r,) uint8 per receiver, rcv (P,) int64 each path's; state (P,) uint64
 *       and sidx (P,) int64 each path's stream); writes the n paths still alive into alive
 *       (M,) int64.
 *
 *   nee(x, ns, lamps, L, lamp_pos, output, a, b, eps, center, far, out, o32, d32, t32, tf,
 *       vi, li, ev) -> k
 *       next-event estimation's first half for vertices a … b − 1 of x, ns (M, 3) f64: the
 *       Warn light per unit output of each lamp (twin_warn_row of warn_kernel.h, lamps the
 *       packed LampPack of L lamps) times output (L,), out[a:b] = 0, and for each lit pair
 *       (e > 0), in vertex then lamp order, its float32 shadow ray (as rays.c's segments:
 *       o32, d32 (K, 3), t32 (K,) clipped to far; tf the f64 length), vertex vi and lamp li
 *       (int32) and ev = e. K ≥ (b − a) L rows; returns the k pairs.
 *
 *   shade(vi, li, ev, result, tf, rgb, out, k)
 *       its second half, after embreex OCCLUDED (result (k,) int32, 0 = blocked):
 *       out[vi] += ev rgb[li] where the segment is clear, in pair order.
 *
 *   stats(sums, per, qq, gathered, light0, luma, tolerance, switch, rr, tail)
 *       a group's per-receiver statistics after a bounce (see the function).
 *
 *   embree_open(path), embree_scene(v32, faces) -> scene, embree_packets(on) -> was
 *       Embree 4 bound from the library at path (once per process); a robust scene of one
 *       triangle mesh (v32 (V, 3) f32 re-centred, faces (F, 3) int32) as embreex builds it;
 *       the rays below in 16-ray packets (default) or one at a time (the same answers).
 *
 *   trace(scene, o, d, alive, center, face_normals, two_sided, idx, x, ns, code) -> m
 *       cast_rays + embreex INTERSECT + meet in one pass: the same rays, the same vertices.
 *
 *   nee_trace(scene, x, ns, lamps, L, lamp_pos, output, rgb, a, b, eps, center, far, out) -> k
 *       nee + embreex OCCLUDED + shade in one pass (k the lit pairs): the same out.
 *
 *   embree_raw(scene, o32, d32, t32, occluded)
 *       the rays traced and nothing else (benchmarks/bounce.py's baselines).
 */
#include "common.h"
#include "embree_direct.h"
#include "warn_kernel.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

#define GOLDEN 0x9E3779B97F4A7C15ULL
#define DIMS_PER_BOUNCE 4

static inline uint64_t mix(uint64_t h)
{
    h ^= h >> 30;
    h *= 0xBF58476D1CE4E5B9ULL;
    h ^= h >> 27;
    h *= 0x94D049BB133111EBULL;
    return h ^ (h >> 31);
}

/* the stream of one sample of a point: twin.streams.uniform_from's first link,
 * mix(state + G sample), the same for every dim (draw takes it once per vertex) */
static inline uint64_t sample_hash(uint64_t state, uint64_t sample)
{
    return mix(state + GOLDEN * sample);
}

/* twin.streams.uniform_from(state, sample, dim), h = sample_hash(state, sample) */
static inline double draw(uint64_t h, uint64_t dim)
{
    h = mix(h + GOLDEN * dim);
    return (double)(h >> 11) * (1.0 / 9007199254740992.0);
}

/* the tangent frame t, b of twin.paths.cosine_dirs about the unit normal n (n, t, b) */
typedef struct {
    double n[3], t[3], b[3];
} frame;

/* frames kept by the bits of their normal, direct-mapped: the vertices of one bounce come
 * in path order, each on any wall of the set, so one kept frame would be recomputed at
 * nearly every vertex; a room's few normals each keep a slot (a mesh of many normals
 * recomputes as before). The same numbers, fewer of them. */
enum { FRAME_SLOTS = 64 };
typedef struct {
    frame slot[FRAME_SLOTS];
    unsigned char ok[FRAME_SLOTS]; /* slot holds a frame */
} frames;

/* the slot of normal n: its three words folded (shifted apart first: an axis normal's bits
 * are all in its words' signs and exponents) and hashed multiplicatively; the 24 bit
 * patterns of the axis normals (±1 and signed zeros) take 24 different slots */
static inline unsigned frame_slot(const double *n)
{
    uint64_t w[3];
    memcpy(w, n, sizeof w);
    uint64_t h = w[0] ^ (w[1] >> 11) ^ (w[2] >> 42);
    h ^= h >> 32;
    return (unsigned)((h * GOLDEN) >> 58); /* 6 bits: FRAME_SLOTS */
}

/* the frame of n, computed into its slot when the slot holds another normal */
static const frame *frame_of(const double *n, frames *c)
{
    const unsigned i = frame_slot(n);
    frame *f = &c->slot[i];
    if (c->ok[i] && memcmp(n, f->n, sizeof f->n) == 0)
        return f;
    memcpy(f->n, n, sizeof f->n);
    c->ok[i] = 1;
    const double a0 = fabs(n[0]) > 0.9 ? 0.0 : 1.0, a1 = fabs(n[0]) > 0.9 ? 1.0 : 0.0;
    /* t = n x a with a2 = 0 */
    double t0 = n[1] * 0.0 - n[2] * a1, t1 = n[2] * a0 - n[0] * 0.0, t2 = n[0] * a1 - n[1] * a0;
    const double tn = sqrt(t0 * t0 + t1 * t1 + t2 * t2);
    t0 /= tn;
    t1 /= tn;
    t2 /= tn;
    f->t[0] = t0;
    f->t[1] = t1;
    f->t[2] = t2;
    f->b[0] = n[1] * t2 - n[2] * t1;
    f->b[1] = n[2] * t0 - n[0] * t2;
    f->b[2] = n[0] * t1 - n[1] * t0;
    return f;
}

/* an empty cache: the first frame_of of each slot computes */
static void frame_reset(frames *c) { memset(c->ok, 0, sizeof c->ok); }

/* two doubles, and a mask of two lanes (GNU C vector extensions: SSE2 on x86-64, NEON on
 * arm64, plain scalar code elsewhere; each operation is IEEE's on each lane, as in scalar C) */
typedef double dv2 __attribute__((vector_size(16)));
typedef int64_t iv2 __attribute__((vector_size(16)));

/* m ? a : b per lane, by the bits: no branch (the concentric map's side |ax| > |ay| is a coin
 * toss per path: a branch on it mispredicts half the time) */
static inline dv2 pick2(iv2 m, dv2 a, dv2 b) { return (dv2)(((iv2)a & m) | ((iv2)b & ~m)); }

/* sin and cos of |x| <= pi/4 by the minimax polynomials of fdlibm's __kernel_sin and
 * __kernel_cos (Sun Microsystems 1993; musl's branch-free form, no tail), error < 1 ulp on
 * that range, where the concentric map's angles lie: no argument reduction and no branch,
 * two paths at once (glibc's sincos reduces and branches, one call per path) */
static inline dv2 sin_quarter(dv2 x)
{
    const double S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03,
                 S3 = -1.98412698298579493134e-04, S4 = 2.75573137070700676789e-06,
                 S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10;
    const dv2 z = x * x, w = z * z;
    const dv2 r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    return pick2((iv2)(x == 0), x, x + z * x * (S1 + z * r)); /* sin(-0) = -0 */
}

static inline dv2 cos_quarter(dv2 x)
{
    const double C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03,
                 C3 = 2.48015872894767294178e-05, C4 = -2.75573143513906633035e-07,
                 C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
    const dv2 z = x * x, w = z * z;
    const dv2 r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    const dv2 hz = 0.5 * z, v = 1.0 - hz;
    return v + (((1.0 - v) - hz) + z * r);
}

/* the concentric disc points (x, y) of two (u, v) (twin.sampling.concentric_disc): r (cos
 * phi, sin phi) with phi = pi/4 ay/ax where |ax| > |ay|, else phi = pi/2 - th, th = pi/4
 * ax/ay, whose cos and sin are th's sin and cos: both angles in [-pi/4, pi/4]. The centre
 * (ax = ay = 0: th = 0 over the guarded 1) gives r = 0 and so (0, 0), as numpy's phi = 0;
 * ax = 0 gives (0, r) (numpy: r cos(fl(pi/2)) = 6e-17 r) */
static inline void disc_point2(dv2 u, dv2 v, dv2 *x, dv2 *y)
{
    const dv2 ax = 2.0 * u - 1.0, ay = 2.0 * v - 1.0, one = {1.0, 1.0};
    const iv2 mag = {INT64_MAX, INT64_MAX}; /* all bits but the sign */
    const iv2 big_x = (iv2)((dv2)((iv2)ax & mag) > (dv2)((iv2)ay & mag));
    const dv2 num = pick2(big_x, ay, ax), den = pick2(big_x, ax, ay);
    const dv2 th = 0.25 * M_PI * num / pick2((iv2)(den == 0), one, den);
    const dv2 sn = sin_quarter(th), cs = cos_quarter(th), r = pick2(big_x, ax, ay);
    *x = r * pick2(big_x, cs, sn);
    *y = r * pick2(big_x, sn, cs);
}

/* disc_point2 of one (u, v) (the other lane idle): the same numbers as in a pair */
static inline void disc_point(double u, double v, double *x, double *y)
{
    dv2 px, py;
    disc_point2((dv2){u, 0.5}, (dv2){v, 0.5}, &px, &py);
    *x = px[0];
    *y = py[0];
}

/* disc points xy[2i], xy[2i + 1] of uv[2i], uv[2i + 1], i < n, two at a time */
static void disc_points_of(Py_ssize_t n, const double *uv, double *xy)
{
    Py_ssize_t i = 0;
    for (; i + 1 < n; i += 2) {
        dv2 px, py;
        disc_point2((dv2){uv[2 * i], uv[2 * i + 2]}, (dv2){uv[2 * i + 1], uv[2 * i + 3]}, &px,
                    &py);
        xy[2 * i] = px[0];
        xy[2 * i + 1] = py[0];
        xy[2 * i + 2] = px[1];
        xy[2 * i + 3] = py[1];
    }
    if (i < n)
        disc_point(uv[2 * i], uv[2 * i + 1], &xy[2 * i], &xy[2 * i + 1]);
}

/* the cosine direction about n of the disc point (x, y) (twin.paths.cosine_dirs) */
static inline void disc_dir(const double *n, double x, double y, frames *cache, double *out)
{
    double zz = 1.0 - (x * x + y * y);
    zz = zz < 0.0 ? 0.0 : (zz > 1.0 ? 1.0 : zz);
    const double z = sqrt(zz);
    const frame *f = frame_of(n, cache);
    for (int a = 0; a < 3; a++)
        out[a] = x * f->t[a] + y * f->b[a] + z * n[a];
}

#define N3(b) ((b).len / (Py_ssize_t)(3 * sizeof(double)))

static PyObject *cast_rays(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer ob, db, ab, cb, o32b, d32b;
    if (!PyArg_ParseTuple(args, "y*y*y*y*w*w*", &ob, &db, &ab, &cb, &o32b, &d32b))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t p = N3(ob), m = ab.len / (Py_ssize_t)sizeof(int64_t);
    if (!twin_need(&db, 3 * p, sizeof(double), "cast_rays d") ||
        !twin_need(&cb, 3, sizeof(double), "cast_rays center") ||
        !twin_need(&o32b, 3 * m, sizeof(float), "cast_rays o32") ||
        !twin_need(&d32b, 3 * m, sizeof(float), "cast_rays d32"))
        goto done;
    {
        const double *o = ob.buf, *d = db.buf, *c = cb.buf;
        const int64_t *al = ab.buf;
        float *o32 = o32b.buf, *d32 = d32b.buf;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < m; i++) {
            const int64_t k = al[i];
            if (k < 0 || k >= p) {
                bad = 1;
                break;
            }
            for (int a = 0; a < 3; a++) {
                o32[3 * i + a] = (float)(o[3 * k + a] - c[a]);
                d32[3 * i + a] = (float)d[3 * k + a];
            }
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "cast_rays: path index out of range");
            goto done;
        }
    }
    ret = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&ob);
    PyBuffer_Release(&db);
    PyBuffer_Release(&ab);
    PyBuffer_Release(&cb);
    PyBuffer_Release(&o32b);
    PyBuffer_Release(&d32b);
    return ret;
}

/* path k met face at distance tf: its vertex n (idx, x = o + t d, the side's normal ns and
 * the face's code, as meet documents) */
static inline void meet_one(const double *o, const double *d, int64_t k, int32_t face,
                            float tf, const double *fn, const unsigned char *two,
                            int64_t *idx, double *x, double *ns, int32_t *code, Py_ssize_t n)
{
    const double t = (double)tf;
    const double *ng = fn + 3 * face, *dk = d + 3 * k;
    const int front = ng[0] * dk[0] + ng[1] * dk[1] + ng[2] * dk[2] < 0;
    const int seen = front | (two[face] != 0);
    idx[n] = k;
    code[n] = seen ? face : -1 - face;
    for (int a = 0; a < 3; a++) {
        x[3 * n + a] = o[3 * k + a] + t * dk[a];
        ns[3 * n + a] = front ? ng[a] : -ng[a];
    }
}

static PyObject *meet(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer b[11];
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*y*y*w*w*w*w*", &b[0], &b[1], &b[2], &b[3], &b[4],
                          &b[5], &b[6], &b[7], &b[8], &b[9], &b[10]))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t p = N3(b[0]), m = b[2].len / (Py_ssize_t)sizeof(int64_t);
    const Py_ssize_t f = N3(b[5]);
    if (!twin_need(&b[1], 3 * p, sizeof(double), "meet d") ||
        !twin_need(&b[3], m, sizeof(int32_t), "meet prim") ||
        !twin_need(&b[4], m, sizeof(float), "meet tfar") ||
        !twin_need(&b[6], f, 1, "meet two_sided") ||
        !twin_need(&b[7], m, sizeof(int64_t), "meet idx") ||
        !twin_need(&b[8], 3 * m, sizeof(double), "meet x") ||
        !twin_need(&b[9], 3 * m, sizeof(double), "meet ns") ||
        !twin_need(&b[10], m, sizeof(int32_t), "meet code"))
        goto done;
    {
        const double *o = b[0].buf, *d = b[1].buf, *fn = b[5].buf;
        const int64_t *al = b[2].buf;
        const int32_t *prim = b[3].buf;
        const float *tf = b[4].buf;
        const unsigned char *two = b[6].buf;
        int64_t *idx = b[7].buf;
        double *x = b[8].buf, *ns = b[9].buf;
        int32_t *code = b[10].buf;
        Py_ssize_t n = 0;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < m; i++) {
            const int32_t face = prim[i];
            if (face < 0)
                continue;
            const int64_t k = al[i];
            if (face >= f || k < 0 || k >= p) {
                bad = 1;
                break;
            }
            meet_one(o, d, k, face, tf[i], fn, two, idx, x, ns, code, n++);
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "meet: face or path index out of range");
            goto done;
        }
        ret = PyLong_FromSsize_t(n);
    }
done:
    for (int k = 0; k < 11; k++)
        PyBuffer_Release(&b[k]);
    return ret;
}

/* a vertex's reflectance (0 on the back of a one-sided face) and transmittance, from its
 * code (meet) and the per-face tables */
static inline const double *code_rho(int32_t code, const double *refl, const double *zero)
{
    return code >= 0 ? refl + 3 * (Py_ssize_t)code : zero;
}

static inline int32_t code_face(int32_t code) { return code >= 0 ? code : -1 - code; }

static const double ZERO3[3] = {0.0, 0.0, 0.0};

static PyObject *gather(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer b[8];
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*w*y*w*", &b[0], &b[1], &b[2], &b[3], &b[4], &b[5],
                          &b[6], &b[7]))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t m = b[0].len / (Py_ssize_t)sizeof(int64_t), p = N3(b[1]), nr = N3(b[7]);
    const Py_ssize_t f = N3(b[3]);
    if (!twin_need(&b[2], m, sizeof(int32_t), "gather code") ||
        !twin_need(&b[4], 3 * m, sizeof(double), "gather e") ||
        !twin_need(&b[5], 3 * p, sizeof(double), "gather acc") ||
        !twin_need(&b[6], p, sizeof(int64_t), "gather rcv"))
        goto done;
    {
        const int64_t *idx = b[0].buf, *rcv = b[6].buf;
        const int32_t *code = b[2].buf;
        const double *beta = b[1].buf, *refl = b[3].buf, *e = b[4].buf;
        double *acc = b[5].buf, *sums = b[7].buf;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < m; i++) {
            const int64_t k = idx[i];
            if (k < 0 || k >= p || rcv[k] < 0 || rcv[k] >= nr || code_face(code[i]) >= f) {
                bad = 1;
                break;
            }
            const double *rho = code_rho(code[i], refl, ZERO3);
            for (int a = 0; a < 3; a++) {
                const double add = beta[3 * k + a] * rho[a] * e[3 * i + a];
                acc[3 * k + a] += add;
                sums[3 * rcv[k] + a] += add;
            }
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "gather: path, receiver or face out of range");
            goto done;
        }
    }
    ret = Py_NewRef(Py_None);
done:
    for (int k = 0; k < 8; k++)
        PyBuffer_Release(&b[k]);
    return ret;
}

/* stats(sums, per, qq, gathered, light0, luma, tolerance, switch, rr, tail): a group's
 * statistics after a bounce, per receiver i of n, as twin/bounce_native.py's numpy lines
 * did (the same operations in the same order): gathered += sums; tail = (sums / per) qq;
 * if switch: rr |= lum(tail) <= tolerance (light0 + lum(gathered / per)), lum(x) =
 * x0 luma0 + x1 luma1 + x2 luma2. sums, gathered, tail (n, 3) f64, per and light0 (n,) f64,
 * qq = q / (1 − q) and luma (3,) f64, rr (n,) uint8. */
static PyObject *stats(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer b[8];
    double tol;
    int sw;
    if (!PyArg_ParseTuple(args, "y*y*y*w*y*y*dpw*w*", &b[0], &b[1], &b[2], &b[3], &b[4], &b[5],
                          &tol, &sw, &b[6], &b[7]))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t n = N3(b[0]);
    if (!twin_need(&b[1], n, sizeof(double), "stats per") ||
        !twin_need(&b[2], 3, sizeof(double), "stats qq") ||
        !twin_need(&b[3], 3 * n, sizeof(double), "stats gathered") ||
        !twin_need(&b[4], n, sizeof(double), "stats light0") ||
        !twin_need(&b[5], 3, sizeof(double), "stats luma") ||
        !twin_need(&b[6], n, 1, "stats rr") || !twin_need(&b[7], 3 * n, sizeof(double), "stats tail"))
        goto done;
    {
        const double *s = b[0].buf, *per = b[1].buf, *qq = b[2].buf, *l0 = b[4].buf;
        const double *lu = b[5].buf;
        double *g = b[3].buf, *tail = b[7].buf;
        unsigned char *rr = b[6].buf;
        for (Py_ssize_t i = 0; i < n; i++) {
            for (int c = 0; c < 3; c++) {
                g[3 * i + c] += s[3 * i + c];
                tail[3 * i + c] = (s[3 * i + c] / per[i]) * qq[c];
            }
            if (!sw)
                continue;
            const double gm0 = g[3 * i] / per[i], gm1 = g[3 * i + 1] / per[i],
                         gm2 = g[3 * i + 2] / per[i];
            const double light = l0[i] + (gm0 * lu[0] + gm1 * lu[1] + gm2 * lu[2]);
            const double lt = tail[3 * i] * lu[0] + tail[3 * i + 1] * lu[1] +
                              tail[3 * i + 2] * lu[2];
            rr[i] = (unsigned char)(rr[i] | (lt <= tol * light));
        }
    }
    ret = Py_NewRef(Py_None);
done:
    for (int k = 0; k < 8; k++)
        PyBuffer_Release(&b[k]);
    return ret;
}

/* one vertex of _onward: updates beta, o, d of path k; 1 if it lives on */
static int onward_one(const double *x, const double *dd, const double *ns, const double *rho,
                      const double *kt, int roulette, uint64_t st, uint64_t sample,
                      uint64_t dim0, double eps, double cutoff, double *beta, double *o,
                      double *d, double *uv)
{
    const uint64_t h = sample_hash(st, sample); /* every draw of this vertex */
    const double kbar = (kt[0] + kt[1] + kt[2]) / 3.0;
    double w[3];
    int through = 0;
    if (kbar > 0) { /* a face that transmits: through or reflected */
        const double rbar = (rho[0] + rho[1] + rho[2]) / 3.0;
        const double pt = kbar / (kbar + rbar > 0 ? kbar + rbar : 1.0);
        through = draw(h, dim0) < pt;
        for (int a = 0; a < 3; a++)
            w[a] = through ? kt[a] / (pt > 0 ? pt : 1.0) : rho[a] / (pt < 1 ? 1.0 - pt : 1.0);
    } else { /* pt = 0: never through, and rho / (1 − 0) is rho (no draw needed: the
              * numbers are counter-based, skipping one changes no other) */
        w[0] = rho[0];
        w[1] = rho[1];
        w[2] = rho[2];
    }
    int live = 1;
    if (roulette) {
        double wm = w[0] > w[1] ? w[0] : w[1];
        wm = wm > w[2] ? wm : w[2];
        const double pr = wm < 1.0 ? wm : 1.0;
        live = draw(h, dim0 + 1) < pr;
        if (!live)
            return 0; /* ended: its throughput and segment are never read again */
        for (int a = 0; a < 3; a++)
            w[a] = w[a] / (pr > 0 ? pr : 1.0);
    }
    double bmax = -INFINITY;
    for (int a = 0; a < 3; a++) {
        beta[a] *= w[a];
        bmax = beta[a] > bmax ? beta[a] : bmax;
    }
    if (!(bmax > cutoff))
        return 0;
    if (through) {
        for (int a = 0; a < 3; a++) {
            d[a] = dd[a];
            o[a] = x[a] + eps * dd[a];
        }
        return 1;
    }
    for (int a = 0; a < 3; a++)
        o[a] = x[a] + eps * ns[a];
    uv[0] = draw(h, dim0 + 2);
    uv[1] = draw(h, dim0 + 3);
    return 2; /* reflected: its new direction from uv, in onward's batch */
}

/* the new directions of a batch of reflected paths: the disc points two at a time over the
 * whole batch, then each path's square root and frame (each path's alone is one dependent
 * chain: over a batch the core overlaps them) */
enum { DIR_BATCH = 64 };

static void batch_dirs(int nb, const Py_ssize_t *vi, const int64_t *pk, const double *uv,
                       const double *ns, double *d, frames *cache)
{
    double xy[2 * DIR_BATCH];
    disc_points_of(nb, uv, xy);
    for (int q = 0; q < nb; q++)
        disc_dir(ns + 3 * vi[q], xy[2 * q], xy[2 * q + 1], cache, d + 3 * pk[q]);
}

static PyObject *onward(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer b[14];
    long long j;
    double eps, cutoff;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*y*y*y*y*Lddw*w*w*w*y*", &b[0], &b[1], &b[2], &b[3],
                          &b[4], &b[5], &b[6], &b[7], &b[8], &j, &eps, &cutoff, &b[9], &b[10],
                          &b[11], &b[12], &b[13]))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t m = b[0].len / (Py_ssize_t)sizeof(int64_t);
    const Py_ssize_t p = b[7].len / (Py_ssize_t)sizeof(uint64_t), n_r = b[6].len;
    const Py_ssize_t f = N3(b[4]);
    if (!twin_need(&b[1], 3 * m, sizeof(double), "onward x") ||
        !twin_need(&b[2], 3 * m, sizeof(double), "onward ns") ||
        !twin_need(&b[3], m, sizeof(int32_t), "onward code") ||
        !twin_need(&b[5], 3 * f, sizeof(double), "onward trans") ||
        !twin_need(&b[13], p, sizeof(int64_t), "onward rcv") ||
        !twin_need(&b[8], p, sizeof(int64_t), "onward sidx") ||
        !twin_need(&b[9], 3 * p, sizeof(double), "onward beta") ||
        !twin_need(&b[10], 3 * p, sizeof(double), "onward o") ||
        !twin_need(&b[11], 3 * p, sizeof(double), "onward d") ||
        !twin_need(&b[12], m, sizeof(int64_t), "onward alive"))
        goto done;
    {
        const int64_t *idx = b[0].buf, *sidx = b[8].buf, *rcv = b[13].buf;
        const int32_t *code = b[3].buf;
        const double *x = b[1].buf, *ns = b[2].buf, *refl = b[4].buf, *trans = b[5].buf;
        const unsigned char *rr = b[6].buf;
        const uint64_t *state = b[7].buf;
        double *beta = b[9].buf, *o = b[10].buf, *d = b[11].buf;
        int64_t *alive = b[12].buf;
        const uint64_t dim0 = (uint64_t)(DIMS_PER_BOUNCE * j);
        Py_ssize_t n = 0;
        int bad = 0;
        frames cache;
        frame_reset(&cache);
        Py_BEGIN_ALLOW_THREADS
        Py_ssize_t vi[DIR_BATCH];
        int64_t pk[DIR_BATCH];
        double uv[2 * DIR_BATCH];
        int nb = 0;
        for (Py_ssize_t i = 0; i < m; i++) {
            const int64_t k = idx[i];
            const int32_t face = code_face(code[i]);
            if (k < 0 || k >= p || rcv[k] < 0 || rcv[k] >= n_r || face >= f) {
                bad = 1;
                break;
            }
            /* the incoming direction is still d[k]: onward_one reads it before it writes */
            const int live = onward_one(x + 3 * i, d + 3 * k, ns + 3 * i,
                                        code_rho(code[i], refl, ZERO3), trans + 3 * face,
                                        rr[rcv[k]], state[k], (uint64_t)sidx[k], dim0, eps,
                                        cutoff, beta + 3 * k, o + 3 * k, d + 3 * k, uv + 2 * nb);
            if (live)
                alive[n++] = k;
            if (live == 2) {
                vi[nb] = i;
                pk[nb] = k;
                if (++nb == DIR_BATCH) {
                    batch_dirs(nb, vi, pk, uv, ns, d, &cache);
                    nb = 0;
                }
            }
        }
        if (!bad)
            batch_dirs(nb, vi, pk, uv, ns, d, &cache);
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "onward: path, receiver or face out of range");
            goto done;
        }
        ret = PyLong_FromSsize_t(n);
    }
done:
    for (int k = 0; k < 14; k++)
        PyBuffer_Release(&b[k]);
    return ret;
}

/* one segment ray as rays.c segment_rays with a normal: from p, eps off its surface on q's
 * side, to eps short of q */
static void segment(const double *pp, const double *nn, const double *qq, double eps,
                    const double *c, double far, float *o, float *d, float *t32, double *tf)
{
    const double px = pp[0], py = pp[1], pz = pp[2];
    double vx = qq[0] - px, vy = qq[1] - py, vz = qq[2] - pz;
    const double nx = nn[0], ny = nn[1], nz = nn[2];
    const double s = (nx * vx + ny * vy + nz * vz >= 0) ? eps : -eps;
    const double sx = s * nx, sy = s * ny, sz = s * nz;
    vx -= sx;
    vy -= sy;
    vz -= sz;
    const double len = sqrt(vx * vx + vy * vy + vz * vz);
    const double inv = 1.0 / (len > 0 ? len : 1.0);
    vx *= inv;
    vy *= inv;
    vz *= inv;
    const double t = len - eps;
    o[0] = (float)(px + (sx - c[0]));
    o[1] = (float)(py + (sy - c[1]));
    o[2] = (float)(pz + (sz - c[2]));
    d[0] = (float)vx;
    d[1] = (float)vy;
    d[2] = (float)vz;
    *tf = t;
    *t32 = (float)(t > far ? far : t);
}

/* the lamps of a packed LampPack (L rows and their tables) into a fresh array, or NULL
 * with an exception set */
static twin_warn_lamp *unpack_lamps(const Py_buffer *prm, Py_ssize_t nl)
{
    if (!twin_need(prm, TWIN_WARN_K * nl, sizeof(double), "nee lamps"))
        return NULL;
    twin_warn_lamp *lamps = PyMem_Malloc((size_t)(nl > 0 ? nl : 1) * sizeof *lamps);
    if (!lamps) {
        PyErr_NoMemory();
        return NULL;
    }
    const double *row = prm->buf;
    const size_t n_doubles = (size_t)(prm->len / (Py_ssize_t)sizeof(double));
    for (Py_ssize_t k = 0; k < nl; k++)
        if (!twin_warn_unpack(row + k * TWIN_WARN_K, &lamps[k]) ||
            !twin_warn_bind(&lamps[k], row, n_doubles)) {
            PyErr_Format(PyExc_ValueError, "nee: lamp %zd has invalid flags or table", k);
            PyMem_Free(lamps);
            return NULL;
        }
    return lamps;
}

/* where next-event estimation's lit pairs go: into the arrays of a shadow-ray batch for
 * embreex (scene NULL: o, d, t32, tf, vi, li, ev, in pair order), or traced at once in
 * Embree (scene: out[v] += ev rgb[l] where clear, in pair order, as shade adds them) */
/* lit pairs kept for tracing in packets: vertex, lamp and light */
enum { SHADOW_BUF = 128 };
typedef struct {
    int32_t v[SHADOW_BUF], l[SHADOW_BUF];
    double e[SHADOW_BUF];
    int n;
} shadow_buf;

/* where next-event estimation's lit pairs go: into the arrays of a shadow-ray batch for
 * embreex (scene NULL: o, d, t32, tf, vi, li, ev, in pair order), or traced in Embree
 * (scene: out[v] += ev rgb[l] where clear, in pair order, as shade adds them), one at a
 * time or (buf) in packets of 16 from the geometry x, ns (vertices), lp (lamps) */
typedef struct {
    twin_rtc_scene scene;
    float *o, *d, *t32;
    double *tf, *ev;
    int32_t *vi, *li;
    const double *rgb;
    double *out;
    shadow_buf *buf;
    const double *x, *ns, *lp, *c;
    double eps, far;
} nee_sink;

/* the waiting pairs' shadow rays (segment's arithmetic, stage by stage over the batch so
 * the square roots and divisions run two at a time), traced in packets of 16, and the
 * clear pairs' light added in pair order */
static void shadow_flush(const nee_sink *s)
{
    shadow_buf *b = s->buf;
    const int n = b->n;
    const double eps = s->eps, *c = s->c;
    double ux[SHADOW_BUF], uy[SHADOW_BUF], uz[SHADOW_BUF], len[SHADOW_BUF];
    double ox[SHADOW_BUF], oy[SHADOW_BUF], oz[SHADOW_BUF];
    for (int q = 0; q < n; q++) {
        const double *pp = s->x + 3 * b->v[q], *nn = s->ns + 3 * b->v[q];
        const double *qq = s->lp + 3 * b->l[q];
        double vx = qq[0] - pp[0], vy = qq[1] - pp[1], vz = qq[2] - pp[2];
        const double sg = (nn[0] * vx + nn[1] * vy + nn[2] * vz >= 0) ? eps : -eps;
        const double sx = sg * nn[0], sy = sg * nn[1], sz = sg * nn[2];
        vx -= sx;
        vy -= sy;
        vz -= sz;
        ux[q] = vx;
        uy[q] = vy;
        uz[q] = vz;
        len[q] = vx * vx + vy * vy + vz * vz;
        ox[q] = pp[0] + (sx - c[0]);
        oy[q] = pp[1] + (sy - c[1]);
        oz[q] = pp[2] + (sz - c[2]);
    }
    for (int q = 0; q < n; q++)
        len[q] = sqrt(len[q]);
    for (int q = 0; q < n; q++) {
        const double inv = 1.0 / (len[q] > 0 ? len[q] : 1.0);
        ux[q] *= inv;
        uy[q] *= inv;
        uz[q] *= inv;
    }
    for (int q0 = 0; q0 < n; q0 += 16) {
        const int m = n - q0 < 16 ? n - q0 : 16;
        twin_rtc_ray16 r;
        int valid[16];
        for (int i = 0; i < 16; i++) {
            const int q = q0 + (i < m ? i : 0);
            const double tf = len[q] - eps;
            valid[i] = (i < m && tf > 0) ? -1 : 0;
            twin_rtc_lane(&r, i, (float)ox[q], (float)oy[q], (float)oz[q], (float)ux[q],
                          (float)uy[q], (float)uz[q], (float)(tf > s->far ? s->far : tf));
        }
        twin_rtc.occluded16(valid, s->scene, &r, NULL);
        for (int i = 0; i < m; i++) {
            if (valid[i] && r.tfar[i] < 0)
                continue; /* blocked */
            const int32_t v = b->v[q0 + i], l = b->l[q0 + i];
            for (int a = 0; a < 3; a++)
                s->out[3 * v + a] += b->e[q0 + i] * s->rgb[3 * l + a];
        }
    }
    b->n = 0;
}

/* one lit pair: vertex v, lamp l, its light e (pair k of the batch) */
static inline void nee_ray(const double *x, const double *ns, Py_ssize_t v, Py_ssize_t l,
                           double e, const double *lp, double eps, const double *c,
                           double far, const nee_sink *s, Py_ssize_t k)
{
    if (s->scene && s->buf) {
        shadow_buf *b = s->buf;
        const int q = b->n++;
        b->v[q] = (int32_t)v;
        b->l[q] = (int32_t)l;
        b->e[q] = e;
        if (b->n == SHADOW_BUF)
            shadow_flush(s);
        return;
    }
    if (s->scene) {
        float o[3], d[3], t32;
        double tf;
        segment(x + 3 * v, ns + 3 * v, lp + 3 * l, eps, c, far, o, d, &t32, &tf);
        if (tf > 0 && twin_rtc_blocked(s->scene, o, d, t32))
            return;
        for (int a = 0; a < 3; a++)
            s->out[3 * v + a] += e * s->rgb[3 * l + a];
        return;
    }
    segment(x + 3 * v, ns + 3 * v, lp + 3 * l, eps, c, far, s->o + 3 * k, s->d + 3 * k,
            s->t32 + k, s->tf + k);
    s->vi[k] = (int32_t)v;
    s->li[k] = (int32_t)l;
    s->ev[k] = e;
}

/* pairs of a batch of vertices that twin_warn_front keeps, at most this many */
enum { NEE_BATCH = 128 };

/* vertices a … b − 1: e = Warn × output per lamp (twin.direct.unit_contributions ×
 * pack.output), out[v] = 0, and one shadow ray per lit pair (e > 0) in vertex then lamp
 * order; returns the pairs. Without table lamps in batches of vertices: the cheap culls of
 * every pair first, then the costly rest of the kept pairs, then their rays, each stage a
 * loop of independent pairs the core overlaps (the same numbers as twin_warn_unit) */
static Py_ssize_t nee_pairs(const twin_warn_lamp *lamps, Py_ssize_t nl, const double *x,
                            const double *ns, Py_ssize_t a, Py_ssize_t b, const double *lp,
                            const double *output, double eps, const double *c, double far,
                            double *row, double *out, const nee_sink *s)
{
    Py_ssize_t k = 0;
    int tables = 0;
    for (Py_ssize_t l = 0; l < nl; l++)
        tables |= (lamps[l].flags & TWIN_WARN_TABLE) != 0;
    if (tables || nl > NEE_BATCH) { /* the row batches a table lamp's angles */
        for (Py_ssize_t v = a; v < b; v++) {
            twin_warn_row(lamps, (size_t)nl, x + 3 * v, ns + 3 * v, row);
            out[3 * v] = out[3 * v + 1] = out[3 * v + 2] = 0.0;
            for (Py_ssize_t l = 0; l < nl; l++) {
                const double e = row[l] * output[l];
                if (e > 0)
                    nee_ray(x, ns, v, l, e, lp, eps, c, far, s, k++);
            }
        }
        if (s->buf)
            shadow_flush(s);
        return k;
    }
    twin_warn_geom g[NEE_BATCH];
    int32_t pv[NEE_BATCH], pl[NEE_BATCH];
    double val[NEE_BATCH];
    Py_ssize_t v = a;
    while (v < b) {
        int nk = 0;
        for (; v < b && nk + nl <= NEE_BATCH; v++) {
            out[3 * v] = out[3 * v + 1] = out[3 * v + 2] = 0.0;
            for (Py_ssize_t l = 0; l < nl; l++) {
                pv[nk] = (int32_t)v;
                pl[nk] = (int32_t)l;
                nk += twin_warn_front(&lamps[l], x + 3 * v, ns + 3 * v, &g[nk]);
            }
        }
        for (int q = 0; q < nk; q++)
            val[q] = twin_warn_tail(&lamps[pl[q]], &g[q], 1) * output[pl[q]];
        for (int q = 0; q < nk; q++)
            if (val[q] > 0)
                nee_ray(x, ns, pv[q], pl[q], val[q], lp, eps, c, far, s, k++);
    }
    if (s->buf)
        shadow_flush(s);
    return k;
}

/* the lamps unpacked, nee_pairs run with the GIL released, the lamps freed: the pairs, or −1
 * with an exception set (the nee and nee_trace wrappers) */
static Py_ssize_t nee_run(const Py_buffer *prm, Py_ssize_t nl, const double *x, const double *ns,
                          Py_ssize_t a, Py_ssize_t e, const double *lp, const double *output,
                          double eps, const double *c, double far, double *out,
                          const nee_sink *sink)
{
    twin_warn_lamp *lamps = unpack_lamps(prm, nl);
    if (!lamps)
        return -1;
    double *row = PyMem_Malloc((size_t)(nl > 0 ? nl : 1) * sizeof *row);
    if (!row) {
        PyMem_Free(lamps);
        PyErr_NoMemory();
        return -1;
    }
    Py_ssize_t k;
    Py_BEGIN_ALLOW_THREADS
    k = nee_pairs(lamps, nl, x, ns, a, e, lp, output, eps, c, far, row, out, sink);
    Py_END_ALLOW_THREADS
    PyMem_Free(lamps);
    PyMem_Free(row);
    return k;
}

static PyObject *nee(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer b[14];
    Py_ssize_t a, e, nl;
    double eps, far;
    if (!PyArg_ParseTuple(args, "y*y*y*ny*y*nndy*dw*w*w*w*w*w*w*w*", &b[0], &b[1], &b[2], &nl,
                          &b[3], &b[4], &a, &e, &eps, &b[5], &far, &b[6], &b[7], &b[8], &b[9],
                          &b[10], &b[11], &b[12], &b[13]))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t m = N3(b[0]), k_max = (e - a) * nl;
    if (a < 0 || e > m || a > e || nl < 0) {
        PyErr_SetString(PyExc_IndexError, "nee: vertex range out of bounds");
        goto done;
    }
    if (!twin_need(&b[1], 3 * m, sizeof(double), "nee ns") ||
        !twin_need(&b[3], 3 * nl, sizeof(double), "nee lamp_pos") ||
        !twin_need(&b[4], nl, sizeof(double), "nee output") ||
        !twin_need(&b[5], 3, sizeof(double), "nee center") ||
        !twin_need(&b[6], 3 * m, sizeof(double), "nee out") ||
        !twin_need(&b[7], 3 * k_max, sizeof(float), "nee o32") ||
        !twin_need(&b[8], 3 * k_max, sizeof(float), "nee d32") ||
        !twin_need(&b[9], k_max, sizeof(float), "nee t32") ||
        !twin_need(&b[10], k_max, sizeof(double), "nee tf") ||
        !twin_need(&b[11], k_max, sizeof(int32_t), "nee vi") ||
        !twin_need(&b[12], k_max, sizeof(int32_t), "nee li") ||
        !twin_need(&b[13], k_max, sizeof(double), "nee ev"))
        goto done;
    {
        const nee_sink sink = {NULL,      b[7].buf,  b[8].buf,  b[9].buf, b[10].buf,
                               b[13].buf, b[11].buf, b[12].buf, NULL,     NULL,
                               NULL,      NULL,      NULL,      NULL,     NULL, 0.0, 0.0};
        const Py_ssize_t k = nee_run(&b[2], nl, b[0].buf, b[1].buf, a, e, b[3].buf, b[4].buf,
                                     eps, b[5].buf, far, b[6].buf, &sink);
        if (k >= 0)
            ret = PyLong_FromSsize_t(k);
    }
done:
    for (int k = 0; k < 14; k++)
        PyBuffer_Release(&b[k]);
    return ret;
}

static PyObject *shade(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer b[7];
    Py_ssize_t k;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*y*w*n", &b[0], &b[1], &b[2], &b[3], &b[4], &b[5],
                          &b[6], &k))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t nl = N3(b[5]), m = N3(b[6]);
    if (!twin_need(&b[0], k, sizeof(int32_t), "shade vi") ||
        !twin_need(&b[1], k, sizeof(int32_t), "shade li") ||
        !twin_need(&b[2], k, sizeof(double), "shade ev") ||
        !twin_need(&b[3], k, sizeof(int32_t), "shade result") ||
        !twin_need(&b[4], k, sizeof(double), "shade tf"))
        goto done;
    {
        const int32_t *vi = b[0].buf, *li = b[1].buf, *r = b[3].buf;
        const double *ev = b[2].buf, *tf = b[4].buf, *rgb = b[5].buf;
        double *out = b[6].buf;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < k; i++) {
            const int32_t v = vi[i], l = li[i];
            if (v < 0 || v >= m || l < 0 || l >= nl) {
                bad = 1;
                break;
            }
            const double t = (r[i] == 0 && tf[i] > 0) ? 0.0 : 1.0;
            for (int c = 0; c < 3; c++)
                out[3 * v + c] += (ev[i] * rgb[3 * l + c]) * t;
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "shade: vertex or lamp index out of range");
            goto done;
        }
    }
    ret = Py_NewRef(Py_None);
done:
    for (int c = 0; c < 7; c++)
        PyBuffer_Release(&b[c]);
    return ret;
}

/* s mod 1 as numpy's remainder for s >= 0 (fmod): on [0, 2), where the sum of a Sobol
 * point and a shift in [0, 1) lies, s or s - 1 (exact: Sterbenz), without fmod's call */
static inline double unit_mod(double s)
{
    return s >= 0.0 && s < 2.0 ? (s >= 1.0 ? s - 1.0 : s) : fmod(s, 1.0);
}

static PyObject *start_rays(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer b[8];
    double eps;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*y*dw*w*", &b[0], &b[1], &b[2], &b[3], &b[4], &b[5],
                          &eps, &b[6], &b[7]))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t nr = N3(b[0]), np_ = b[2].len / (Py_ssize_t)sizeof(int64_t);
    const Py_ssize_t ns = b[4].len / (Py_ssize_t)(2 * sizeof(double));
    if (!twin_need(&b[1], 3 * nr, sizeof(double), "start_rays normals") ||
        !twin_need(&b[3], np_, sizeof(int64_t), "start_rays sidx") ||
        !twin_need(&b[5], 2 * nr, sizeof(double), "start_rays shift") ||
        !twin_need(&b[6], 3 * np_, sizeof(double), "start_rays o") ||
        !twin_need(&b[7], 3 * np_, sizeof(double), "start_rays d"))
        goto done;
    {
        const double *pp = b[0].buf, *nn = b[1].buf, *sob = b[4].buf, *shift = b[5].buf;
        const int64_t *rcv = b[2].buf, *sidx = b[3].buf;
        double *o = b[6].buf, *d = b[7].buf;
        int bad = 0;
        frames cache;
        frame_reset(&cache);
        Py_BEGIN_ALLOW_THREADS
        Py_ssize_t vi[DIR_BATCH];
        int64_t pk[DIR_BATCH];
        double uv[2 * DIR_BATCH];
        int nb = 0;
        for (Py_ssize_t i = 0; i < np_; i++) {
            const int64_t r = rcv[i], s = sidx[i];
            if (r < 0 || r >= nr || s < 0 || s >= ns) {
                bad = 1;
                break;
            }
            /* (sob[s] + shift[r]) % 1.0, numpy's remainder */
            uv[2 * nb] = unit_mod(sob[2 * s] + shift[2 * r]);
            uv[2 * nb + 1] = unit_mod(sob[2 * s + 1] + shift[2 * r + 1]);
            vi[nb] = (Py_ssize_t)r;
            pk[nb] = (int64_t)i;
            if (++nb == DIR_BATCH) {
                batch_dirs(nb, vi, pk, uv, nn, d, &cache);
                nb = 0;
            }
            for (int a = 0; a < 3; a++)
                o[3 * i + a] = pp[3 * r + a] + eps * nn[3 * r + a];
        }
        if (!bad)
            batch_dirs(nb, vi, pk, uv, nn, d, &cache);
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "start_rays: receiver or sample out of range");
            goto done;
        }
    }
    ret = Py_NewRef(Py_None);
done:
    for (int k = 0; k < 8; k++)
        PyBuffer_Release(&b[k]);
    return ret;
}

/* ---- Embree from C (embree_direct.h): the walk's rays traced where they are built ---- */

static const char SCENE_CAPSULE[] = "twin._native.bounce.scene";

/* the rays of trace, nee_trace and embree_raw in packets of 16 (rtcIntersect16,
 * rtcOccluded16: Embree's SIMD traversal of 16 rays at once), else one at a time */
static int packets = 1;

static PyObject *embree_packets(PyObject *self, PyObject *args)
{
    (void)self;
    int on;
    if (!PyArg_ParseTuple(args, "p", &on))
        return NULL;
    const int was = packets;
    packets = on;
    return PyBool_FromLong(was);
}

static void scene_free(PyObject *cap)
{
    twin_rtc_scene s = PyCapsule_GetPointer(cap, SCENE_CAPSULE);
    if (s && twin_rtc.release_scene)
        twin_rtc.release_scene(s);
}

static twin_rtc_scene scene_of(PyObject *cap)
{
    return PyCapsule_GetPointer(cap, SCENE_CAPSULE); /* NULL with TypeError/ValueError set */
}

static PyObject *embree_open(PyObject *self, PyObject *args)
{
    (void)self;
    const char *path;
    if (!PyArg_ParseTuple(args, "s", &path))
        return NULL;
    const char *why = twin_rtc_open(path);
    if (why) {
        PyErr_Format(PyExc_OSError, "embree_open(%s): %s", path, why);
        return NULL;
    }
    return Py_NewRef(Py_None);
}

/* embree_scene(v32, faces) -> capsule: vertices (V, 3) float32 (re-centred as the caster's),
 * faces (F, 3) int32, in a robust scene as embreex builds it */
static PyObject *embree_scene(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer vb, fb;
    if (!twin_rtc.device) {
        PyErr_SetString(PyExc_RuntimeError, "embree_scene: embree_open first");
        return NULL;
    }
    if (!PyArg_ParseTuple(args, "y*y*", &vb, &fb))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t nv = vb.len / (Py_ssize_t)(3 * sizeof(float));
    const Py_ssize_t nf = fb.len / (Py_ssize_t)(3 * sizeof(int32_t));
    const float *v = vb.buf;
    const int32_t *f = fb.buf;
    for (Py_ssize_t i = 0; i < 3 * nf; i++)
        if (f[i] < 0 || f[i] >= nv) {
            PyErr_SetString(PyExc_IndexError, "embree_scene: face vertex out of range");
            goto done;
        }
    twin_rtc_scene s = twin_rtc.new_scene(twin_rtc.device);
    twin_rtc_geometry g = s ? twin_rtc.new_geometry(twin_rtc.device,
                                                    TWIN_RTC_GEOMETRY_TYPE_TRIANGLE) : NULL;
    float *vv = g ? twin_rtc.set_new_geometry_buffer(g, TWIN_RTC_BUFFER_TYPE_VERTEX, 0,
                                                     TWIN_RTC_FORMAT_FLOAT3, 4 * sizeof(float),
                                                     (size_t)nv) : NULL;
    unsigned *ff = vv ? twin_rtc.set_new_geometry_buffer(g, TWIN_RTC_BUFFER_TYPE_INDEX, 0,
                                                         TWIN_RTC_FORMAT_UINT3,
                                                         3 * sizeof(unsigned), (size_t)nf)
                      : NULL;
    if (!ff) {
        if (g)
            twin_rtc.release_geometry(g);
        if (s)
            twin_rtc.release_scene(s);
        PyErr_Format(PyExc_RuntimeError, "embree_scene: Embree error %d",
                     twin_rtc.get_device_error(twin_rtc.device));
        goto done;
    }
    twin_rtc.set_scene_flags(s, TWIN_RTC_SCENE_FLAG_ROBUST);
    for (Py_ssize_t i = 0; i < nv; i++) {
        vv[4 * i] = v[3 * i];
        vv[4 * i + 1] = v[3 * i + 1];
        vv[4 * i + 2] = v[3 * i + 2];
        vv[4 * i + 3] = 0.0f;
    }
    for (Py_ssize_t i = 0; i < 3 * nf; i++)
        ff[i] = (unsigned)f[i];
    Py_BEGIN_ALLOW_THREADS
    twin_rtc.commit_geometry(g);
    twin_rtc.attach_geometry(s, g);
    twin_rtc.release_geometry(g);
    twin_rtc.commit_scene(s);
    Py_END_ALLOW_THREADS
    ret = PyCapsule_New(s, SCENE_CAPSULE, scene_free);
    if (!ret)
        twin_rtc.release_scene(s);
done:
    PyBuffer_Release(&vb);
    PyBuffer_Release(&fb);
    return ret;
}

/* the first faces (−1: none) and distances of paths al[0 … n − 1] (n ≤ 16): their float32
 * rays (cast_rays' numbers) filled into one rtcIntersect16 packet */
static void path_packet(twin_rtc_scene scene, const double *o, const double *d, const double *c,
                        const int64_t *al, int n, int32_t *face, float *tf)
{
    twin_rtc_rayhit16 r;
    int valid[16];
    for (int i = 0; i < 16; i++) {
        const int64_t k = al[i < n ? i : 0];
        const double *ok = o + 3 * k, *dk = d + 3 * k;
        valid[i] = i < n ? -1 : 0;
        twin_rtc_lane(&r.ray, i, (float)(ok[0] - c[0]), (float)(ok[1] - c[1]),
                      (float)(ok[2] - c[2]), (float)dk[0], (float)dk[1], (float)dk[2],
                      TWIN_RTC_FAR);
    }
    twin_rtc_hits16(scene, valid, &r, n, face, tf);
}

/* trace(scene, o, d, alive, center, face_normals, two_sided, idx, x, ns, code) -> m:
 * cast_rays, embreex INTERSECT and meet in one pass (the same float32 rays, the same answers) */
static PyObject *trace(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *cap;
    Py_buffer b[10];
    if (!PyArg_ParseTuple(args, "Oy*y*y*y*y*y*w*w*w*w*", &cap, &b[0], &b[1], &b[2], &b[3],
                          &b[4], &b[5], &b[6], &b[7], &b[8], &b[9]))
        return NULL;
    PyObject *ret = NULL;
    const twin_rtc_scene scene = scene_of(cap);
    const Py_ssize_t p = N3(b[0]), m = b[2].len / (Py_ssize_t)sizeof(int64_t);
    const Py_ssize_t f = N3(b[4]);
    if (!scene || !twin_need(&b[1], 3 * p, sizeof(double), "trace d") ||
        !twin_need(&b[3], 3, sizeof(double), "trace center") ||
        !twin_need(&b[5], f, 1, "trace two_sided") ||
        !twin_need(&b[6], m, sizeof(int64_t), "trace idx") ||
        !twin_need(&b[7], 3 * m, sizeof(double), "trace x") ||
        !twin_need(&b[8], 3 * m, sizeof(double), "trace ns") ||
        !twin_need(&b[9], m, sizeof(int32_t), "trace code"))
        goto done;
    {
        const double *o = b[0].buf, *d = b[1].buf, *c = b[3].buf, *fn = b[4].buf;
        const int64_t *al = b[2].buf;
        const unsigned char *two = b[5].buf;
        int64_t *idx = b[6].buf;
        double *x = b[7].buf, *ns = b[8].buf;
        int32_t *code = b[9].buf;
        Py_ssize_t n = 0;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
        float tf[16];
        int32_t face[16];
        for (Py_ssize_t i0 = 0; i0 < m && !bad; i0 += 16) {
            const int nb = m - i0 < 16 ? (int)(m - i0) : 16;
            for (int q = 0; q < nb; q++)
                if (al[i0 + q] < 0 || al[i0 + q] >= p)
                    bad = 1;
            if (bad)
                break;
            if (packets) {
                path_packet(scene, o, d, c, al + i0, nb, face, tf);
            } else {
                for (int q = 0; q < nb; q++) {
                    const double *ok = o + 3 * al[i0 + q], *dk = d + 3 * al[i0 + q];
                    face[q] = twin_rtc_first(scene, (float)(ok[0] - c[0]), (float)(ok[1] - c[1]),
                                             (float)(ok[2] - c[2]), (float)dk[0], (float)dk[1],
                                             (float)dk[2], &tf[q]);
                }
            }
            for (int q = 0; q < nb; q++) {
                if (face[q] < 0)
                    continue;
                if (face[q] >= f) {
                    bad = 1;
                    break;
                }
                meet_one(o, d, al[i0 + q], face[q], tf[q], fn, two, idx, x, ns, code, n++);
            }
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "trace: face or path index out of range");
            goto done;
        }
        ret = PyLong_FromSsize_t(n);
    }
done:
    for (int k = 0; k < 10; k++)
        PyBuffer_Release(&b[k]);
    return ret;
}

/* nee_trace(scene, x, ns, lamps, L, lamp_pos, output, rgb, a, b, eps, center, far, out) -> k:
 * nee, embreex OCCLUDED and shade for vertices a … b − 1 in one pass, each lit pair's shadow
 * ray traced as it is built; k the lit pairs (their rays: all but those shorter than their
 * offsets, which nothing can block) */
static PyObject *nee_trace(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *cap;
    Py_buffer b[8];
    Py_ssize_t a, e, nl;
    double eps, far;
    if (!PyArg_ParseTuple(args, "Oy*y*y*ny*y*y*nndy*dw*", &cap, &b[0], &b[1], &b[2], &nl,
                          &b[3], &b[4], &b[5], &a, &e, &eps, &b[6], &far, &b[7]))
        return NULL;
    PyObject *ret = NULL;
    const twin_rtc_scene scene = scene_of(cap);
    const Py_ssize_t m = N3(b[0]);
    if (!scene)
        goto done;
    if (a < 0 || e > m || a > e || nl < 0) {
        PyErr_SetString(PyExc_IndexError, "nee_trace: vertex range out of bounds");
        goto done;
    }
    if (!twin_need(&b[1], 3 * m, sizeof(double), "nee_trace ns") ||
        !twin_need(&b[3], 3 * nl, sizeof(double), "nee_trace lamp_pos") ||
        !twin_need(&b[4], nl, sizeof(double), "nee_trace output") ||
        !twin_need(&b[5], 3 * nl, sizeof(double), "nee_trace rgb") ||
        !twin_need(&b[6], 3, sizeof(double), "nee_trace center") ||
        !twin_need(&b[7], 3 * m, sizeof(double), "nee_trace out"))
        goto done;
    {
        shadow_buf buf;
        buf.n = 0;
        const nee_sink sink = {scene,    NULL,     NULL,     NULL,     NULL,
                               NULL,     NULL,     NULL,     b[5].buf, b[7].buf,
                               packets ? &buf : NULL,
                               b[0].buf, b[1].buf, b[3].buf, b[6].buf, eps, far};
        const Py_ssize_t k = nee_run(&b[2], nl, b[0].buf, b[1].buf, a, e, b[3].buf, b[4].buf,
                                     eps, b[6].buf, far, b[7].buf, &sink);
        if (k >= 0)
            ret = PyLong_FromSsize_t(k);
    }
done:
    for (int k = 0; k < 8; k++)
        PyBuffer_Release(&b[k]);
    return ret;
}

/* embree_raw(scene, o32, d32, t32, occluded) -> None: the rays (N, 3) float32 traced and
 * nothing else (t32 (N,) or empty: tfar 1e37; in packets or one at a time, as
 * embree_packets says), the baselines of benchmarks/bounce.py */
static PyObject *embree_raw(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *cap;
    Py_buffer b[3];
    int occluded;
    if (!PyArg_ParseTuple(args, "Oy*y*y*p", &cap, &b[0], &b[1], &b[2], &occluded))
        return NULL;
    PyObject *ret = NULL;
    const twin_rtc_scene scene = scene_of(cap);
    const Py_ssize_t n = b[0].len / (Py_ssize_t)(3 * sizeof(float));
    const int has_t = b[2].len > 0;
    if (!scene || !twin_need(&b[1], 3 * n, sizeof(float), "embree_raw d32") ||
        (has_t && !twin_need(&b[2], n, sizeof(float), "embree_raw t32")))
        goto done;
    {
        const float *o = b[0].buf, *d = b[1].buf, *t = b[2].buf;
        volatile unsigned sink = 0;
        Py_BEGIN_ALLOW_THREADS
        unsigned acc = 0;
        float far16[16];
        unsigned char go[16], blocked[16];
        int32_t face[16];
        for (int q = 0; q < 16; q++) {
            far16[q] = TWIN_RTC_FAR;
            go[q] = 1;
        }
        for (Py_ssize_t i = 0; i < n; i += (packets ? 16 : 1)) {
            const int nb = packets ? (n - i < 16 ? (int)(n - i) : 16) : 1;
            if (packets && occluded) {
                twin_rtc_blocked16(scene, nb, o + 3 * i, d + 3 * i, has_t ? t + i : far16, go,
                                   blocked);
                acc += blocked[0];
            } else if (packets) {
                float hit[16];
                twin_rtc_first16(scene, nb, o + 3 * i, d + 3 * i, face, hit);
                acc += (unsigned)face[0];
            } else if (occluded) {
                acc += (unsigned)twin_rtc_blocked(scene, o + 3 * i, d + 3 * i,
                                                  has_t ? t[i] : TWIN_RTC_FAR);
            } else {
                float hit;
                acc += (unsigned)twin_rtc_first(scene, o[3 * i], o[3 * i + 1], o[3 * i + 2],
                                                d[3 * i], d[3 * i + 1], d[3 * i + 2], &hit);
            }
        }
        sink = acc;
        Py_END_ALLOW_THREADS
        (void)sink;
        ret = Py_NewRef(Py_None);
    }
done:
    for (int k = 0; k < 3; k++)
        PyBuffer_Release(&b[k]);
    return ret;
}

static PyObject *disc_points(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer ub, xb;
    if (!PyArg_ParseTuple(args, "y*w*", &ub, &xb))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t n = ub.len / (Py_ssize_t)(2 * sizeof(double));
    if (!twin_need(&xb, 2 * n, sizeof(double), "disc_points xy"))
        goto done;
    {
        const double *uv = ub.buf;
        double *xy = xb.buf;
        Py_BEGIN_ALLOW_THREADS
        disc_points_of(n, uv, xy);
        Py_END_ALLOW_THREADS
    }
    ret = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&ub);
    PyBuffer_Release(&xb);
    return ret;
}

static PyMethodDef methods[] = {
    {"disc_points", disc_points, METH_VARARGS,
     "disc_points(uv, xy): the concentric disc points of uv (N, 2) f64 into xy (N, 2)"},
    {"stats", stats, METH_VARARGS,
     "stats(sums, per, qq, gathered, light0, luma, tolerance, switch, rr, tail): a group's "
     "per-receiver statistics after a bounce (see bounce.c)"},
    {"embree_packets", embree_packets, METH_VARARGS,
     "embree_packets(on) -> was: rays in packets of 16, or one at a time"},
    {"embree_open", embree_open, METH_VARARGS,
     "embree_open(path): bind Embree 4 from the library at path (once per process)"},
    {"embree_scene", embree_scene, METH_VARARGS,
     "embree_scene(v32, faces) -> scene: a robust Embree scene of one triangle mesh"},
    {"trace", trace, METH_VARARGS,
     "trace(scene, o, d, alive, center, face_normals, two_sided, idx, x, ns, code) -> m: "
     "cast_rays, INTERSECT and meet in one pass"},
    {"nee_trace", nee_trace, METH_VARARGS,
     "nee_trace(scene, x, ns, lamps, L, lamp_pos, output, rgb, a, b, eps, center, far, out) "
     "-> k: nee, OCCLUDED and shade in one pass"},
    {"embree_raw", embree_raw, METH_VARARGS,
     "embree_raw(scene, o32, d32, t32, occluded): trace the rays and nothing else"},
    {"start_rays", start_rays, METH_VARARGS,
     "start_rays(p, nr, rcv, sidx, sob, shift, eps, o, d): each path's first segment"},
    {"cast_rays", cast_rays, METH_VARARGS,
     "cast_rays(o, d, alive, center, o32, d32): the alive paths' float32 rays, re-centred"},
    {"meet", meet, METH_VARARGS,
     "meet(o, d, alive, prim, tfar, face_normals, two_sided, refl, trans, idx, x, dd, ns, "
     "rho, kt) -> m: the vertices of the paths that met a surface (see bounce.c)"},
    {"gather", gather, METH_VARARGS,
     "gather(idx, beta, rho, e, acc, rcv, sums): add beta rho e to acc and per receiver"},
    {"onward", onward, METH_VARARGS,
     "onward(idx, x, dd, ns, rho, kt, roulette, state, sidx, j, eps, cutoff, beta, o, d, "
     "alive) -> n: the next segment of each path, the n alive written to alive"},
    {"nee", nee, METH_VARARGS,
     "nee(x, ns, lamps, L, lamp_pos, output, a, b, eps, center, far, out, o32, d32, t32, tf, "
     "vi, li, ev) -> k: the Warn light of vertices a..b-1 and their lit pairs' shadow rays"},
    {"shade", shade, METH_VARARGS,
     "shade(vi, li, ev, result, tf, rgb, out, k): out[vi] += ev rgb[li] where clear"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "bounce",
                                    "The bounce gather's path kernels (see bounce.c)", -1,
                                    methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_bounce(void) { return PyModule_Create(&module); }
