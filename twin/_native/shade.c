/* Fused passes of the ray-traced preview (twin/render/native_path.py), one call per chunk of rays.
 *
 * The numpy path of twin/render/numpy_path.py is the reference; these passes compute the same
 * formulas in one sweep over the pixels (and the pixel-lamp pairs) instead of one numpy
 * pass per quantity:
 *
 *   camera_rays  pinhole rays of a range of pixels (twin/render/camera.py), float64 and the float32
 *                re-centred copy Embree takes
 *   hits         Embree's first hits -> hit points, viewer-side geometric and smooth normals
 *                (barycentric interpolation of corner normals), face flags; writes depth
 *   pairs        per lamp, the lit pixel-lamp pairs: E_perp from warn_kernel.h (its two
 *                stages), E = E_perp max(N.L, 0), the specular term k_s s E_perp (Blinn
 *                (N.H)^n or Phong (V.R)^n, stable exp(n log x)), and the float32 shadow ray
 *                of each pair (as twin.raycast.base.segment_rays builds it)
 *   gel_blocked  of the rays Embree found blocked, those whose segment meets a box around
 *                the transmissive faces (they step through the gels in twin/render/native_path.py)
 *   accumulate   L = (rho (E_a + sum_l v_l w_l rgb_l) + sum_l v_l spec_l rgb_l)/pi with
 *                v_l Embree's OCCLUDED answer (or a given visibility; RGB through gels),
 *                weighted and added into the image rows
 *
 * Arrays come through the buffer protocol (see common.h); the Python side (twin/render/native_path.py)
 * makes them contiguous with the right dtype, and every size is checked here again. The
 * GIL is released while computing so the renderer's chunks run on both cores.
 */
#include "common.h"
#include "warn_kernel.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* face flags (per face on input, per hit on output) */
#define F_SMOOTH 1u /* corner normals differ from the face normal: interpolate */
#define F_TWO 2u    /* two-sided material */
#define F_CLEAR 4u  /* transmissive: the ray continues */
#define F_SHINY 8u  /* k_s > 0 */
/* per-hit flags */
#define H_FRONT 16u /* seen from the winding normal's side */
#define H_OK 32u    /* reflects light (front or two-sided) */

#define HALFWAY_EPS 1e-12
#define MIRROR_EPS (4.0 * 2.220446049250313e-16)
#define TINY 1e-300
#define FAR 1e30
#define PI 3.141592653589793
/* hits per block of the pairs pass (gathered on the stack) */
#define PAIR_BLOCK 64

static void release(Py_buffer *b, int n)
{
    for (int i = 0; i < n; i++)
        if (b[i].obj != NULL)
            PyBuffer_Release(&b[i]);
}

/* ---------------------------------------------------------------- camera rays */

static PyObject *camera_rays(PyObject *self, PyObject *args)
{
    (void)self;
    Py_ssize_t a, b, w, h;
    double t;
    Py_buffer B[6] = {{0}};
    if (!PyArg_ParseTuple(args, "nnnndy*y*y*w*w*w*", &a, &b, &w, &h, &t, &B[0], &B[1], &B[2],
                          &B[3], &B[4], &B[5]))
        return NULL;
    Py_ssize_t n = b - a;
    int good = a >= 0 && b >= a && b <= w * h && w > 0 && h > 0;
    good = good && twin_need(&B[0], 9, 8, "axes") && twin_need(&B[1], 3, 8, "position") &&
           twin_need(&B[2], 3, 8, "center") &&
           (B[3].len == 0 || twin_need(&B[3], 3 * n, 4, "o32")) &&
           (B[4].len == 0 || twin_need(&B[4], 3 * n, 4, "d32")) &&
           twin_need(&B[5], 3 * n, 8, "d64");
    if (!good) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "camera_rays: bad pixel range");
        release(B, 6);
        return NULL;
    }
    const double *ax = B[0].buf, *pos = B[1].buf, *c = B[2].buf;
    float *o32 = B[3].len ? B[3].buf : NULL, *d32 = B[4].len ? B[4].buf : NULL;
    double *d64 = B[5].buf;
    Py_BEGIN_ALLOW_THREADS
    const double *r = ax, *u = ax + 3, *f = ax + 6;
    float oc[3];
    for (int k = 0; k < 3; k++)
        oc[k] = (float)(pos[k] - c[k]);
    Py_ssize_t p = a;
    while (p < b) { /* row by row: x depends on the column only, y on the row */
        Py_ssize_t i = p / w, j = p % w;
        double y = (1.0 - 2.0 * ((double)i + 0.5) / (double)h) * t * (double)h / (double)w;
        double fy[3] = {f[0] + y * u[0], f[1] + y * u[1], f[2] + y * u[2]};
        for (; j < w && p < b; j++, p++) {
            /* the formulas of twin.render.camera.pixel_rays, in its order of operations */
            double x = (2.0 * ((double)j + 0.5) / (double)w - 1.0) * t;
            double d[3];
            for (int k = 0; k < 3; k++)
                d[k] = fy[k] + x * r[k];
            double s = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            Py_ssize_t q = 3 * (p - a);
            for (int k = 0; k < 3; k++) {
                double v = d[k] / s;
                d64[q + k] = v;
                if (d32 != NULL)
                    d32[q + k] = (float)v;
                if (o32 != NULL)
                    o32[q + k] = oc[k];
            }
        }
    }
    Py_END_ALLOW_THREADS
    release(B, 6);
    Py_RETURN_NONE;
}

/* ---------------------------------------------------------------- first hits */

/* the viewer-side geometric normal gv and shading normal ns of a hit on face f (normal
 * ng, flags kf, corner normals c) at barycentrics (u, v) seen along d; returns whether the
 * eye is on the winding normal's side */
static inline int hit_normals(const double *ng, uint8_t kf, const double *c, double u, double v,
                              const double *d, double *gv, double *ns)
{
    int front = ng[0] * d[0] + ng[1] * d[1] + ng[2] * d[2] <= 0.0;
    double sgn = front ? 1.0 : -1.0;
    for (int k = 0; k < 3; k++) {
        gv[k] = ng[k] * sgn;
        ns[k] = gv[k];
    }
    if (!(kf & F_SMOOTH))
        return front;
    double w0 = 1.0 - u - v;
    double s[3];
    for (int k = 0; k < 3; k++)
        s[k] = w0 * c[k] + u * c[3 + k] + v * c[6 + k];
    double n2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
    double inv = 1.0 / sqrt(n2 > 0 ? n2 : 1.0);
    for (int k = 0; k < 3; k++)
        s[k] = s[k] * inv * sgn;
    /* at silhouettes an interpolated normal can face away from the eye: keep the face's */
    if (s[0] * d[0] + s[1] * d[1] + s[2] * d[2] < 0.0)
        for (int k = 0; k < 3; k++)
            ns[k] = s[k];
    return front;
}

enum { HO, HD, HPRIM, HU, HV, HTF, HFN, HCORN, HKIND, HDEPTH, HROW, HFACE, HX, HN, HG, HDIR,
       HT, HFL, HNB };

/* the sizes of hits()'s buffers, checked against n rays and the faces (a Python error set
 * and 0 when one is wrong) */
static int hits_sizes_ok(Py_buffer *B, Py_ssize_t n, Py_ssize_t ostride)
{
    Py_ssize_t nf = B[HKIND].len;
    int good = (ostride == 0 || ostride == 3) && n >= 0 &&
               twin_need(&B[HO], ostride ? 3 * n : 3, 8, "origins") &&
               twin_need(&B[HD], 3 * n, 8, "dirs") && twin_need(&B[HPRIM], n, 4, "primID") &&
               twin_need(&B[HU], n, 4, "u") && twin_need(&B[HV], n, 4, "v") &&
               twin_need(&B[HTF], n, 4, "tfar") && twin_need(&B[HFN], 3 * nf, 8, "face normals") &&
               twin_need(&B[HCORN], 9 * nf, 8, "corner normals") &&
               twin_need(&B[HROW], n, 8, "out rows") && twin_need(&B[HFACE], n, 4, "out faces") &&
               twin_need(&B[HX], 3 * n, 8, "out x") && twin_need(&B[HN], 3 * n, 8, "out n") &&
               twin_need(&B[HG], 3 * n, 8, "out g") && twin_need(&B[HDIR], 3 * n, 8, "out d") &&
               twin_need(&B[HT], n, 8, "out t") && twin_need(&B[HFL], n, 1, "out flags");
    if (!good && !PyErr_Occurred())
        PyErr_SetString(PyExc_ValueError, "hits: o_stride must be 0 or 3, n >= 0");
    return good;
}

/* hits(n, row0, o64, o_stride, d64, prim, u, v, tfar, fn, corners, kind, depth,
 *      out_idx, out_face, out_x, out_n, out_g, out_d, out_t, out_flags) -> m hits
 * o64 (n, 3), or (1, 3) with o_stride 0 (a camera's rays); out_idx int64: the hits' ray
 * indices; depth: float64 image depth, written at row0 + ray index for every ray (inf for
 * a miss; empty: not written). */
static PyObject *hits(PyObject *self, PyObject *args)
{
    (void)self;
    Py_ssize_t n, row0, ostride;
    Py_buffer B[HNB] = {{0}};
    if (!PyArg_ParseTuple(args, "nny*ny*y*y*y*y*y*y*y*w*w*w*w*w*w*w*w*w*", &n, &row0,
                          &B[HO], &ostride, &B[HD], &B[HPRIM], &B[HU], &B[HV], &B[HTF],
                          &B[HFN], &B[HCORN], &B[HKIND], &B[HDEPTH], &B[HROW], &B[HFACE],
                          &B[HX], &B[HN], &B[HG], &B[HDIR], &B[HT], &B[HFL]))
        return NULL;
    if (!hits_sizes_ok(B, n, ostride)) {
        release(B, HNB);
        return NULL;
    }
    Py_ssize_t nf = B[HKIND].len, nd = B[HDEPTH].len / 8;
    const double *o = B[HO].buf, *dd = B[HD].buf, *fn = B[HFN].buf, *cn = B[HCORN].buf;
    const int32_t *prim = B[HPRIM].buf;
    const float *ub = B[HU].buf, *vb = B[HV].buf, *tb = B[HTF].buf;
    const uint8_t *kind = B[HKIND].buf;
    double *depth = B[HDEPTH].len ? B[HDEPTH].buf : NULL;
    int64_t *rrow = B[HROW].buf;
    int32_t *rface = B[HFACE].buf;
    double *rx = B[HX].buf, *rn = B[HN].buf, *rg = B[HG].buf, *rd = B[HDIR].buf, *rt = B[HT].buf;
    uint8_t *rfl = B[HFL].buf;
    Py_ssize_t m = 0;
    int bad_face = 0, bad_row = 0;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < n; i++) {
        int32_t f = prim[i];
        int64_t row = (int64_t)(row0 + i);
        if (depth != NULL && (row < 0 || row >= nd)) {
            bad_row = 1;
            break;
        }
        if (f < 0) { /* a miss: no surface, infinitely far */
            if (depth != NULL)
                depth[row] = INFINITY;
            continue;
        }
        if (f >= nf) {
            bad_face = 1;
            break;
        }
        const double *d = dd + 3 * i, *oi = o + ostride * i;
        double t = (double)tb[i];
        for (int k = 0; k < 3; k++) {
            rx[3 * m + k] = oi[k] + t * d[k];
            rd[3 * m + k] = d[k];
        }
        uint8_t kf = kind[f];
        int front = hit_normals(fn + 3 * f, kf, cn + 9 * f, (double)ub[i], (double)vb[i], d,
                                rg + 3 * m, rn + 3 * m);
        rrow[m] = (int64_t)i;
        rface[m] = f;
        rt[m] = t;
        rfl[m] = (uint8_t)((kf & (F_SMOOTH | F_TWO | F_CLEAR | F_SHINY)) |
                           (front ? H_FRONT : 0u) | ((front || (kf & F_TWO)) ? H_OK : 0u));
        if (depth != NULL)
            depth[row] = t;
        m++;
    }
    Py_END_ALLOW_THREADS
    release(B, HNB);
    if (bad_face || bad_row) {
        PyErr_SetString(PyExc_ValueError, bad_face ? "hits: face index out of range"
                                                   : "hits: row out of range");
        return NULL;
    }
    return PyLong_FromSsize_t(m);
}

/* ---------------------------------------------------------------- pairs */

/* the specular lobe cos^n of a clamped cosine (twin.reflect.lobe) */
static inline double lobe(double x, double n)
{
    x = x < -1.0 ? -1.0 : (x > 1.0 ? 1.0 : x);
    if (!(x > 0.0))
        return 0.0;
    if (isinf(n))
        return x >= 1.0 - MIRROR_EPS ? 1.0 : 0.0;
    if (n == 0.0)
        return 1.0;
    return exp(n * log(x > TINY ? x : TINY));
}

/* twin.reflect.blinn_specular / phong_specular for unit n, l, v */
static inline double specular(const double *n, const double *l, const double *v, double ns,
                              int phong)
{
    double nl = n[0] * l[0] + n[1] * l[1] + n[2] * l[2];
    double nv = n[0] * v[0] + n[1] * v[1] + n[2] * v[2];
    if (!(nl > 0) || !(nv > 0))
        return 0.0;
    if (phong) {
        double r[3];
        for (int k = 0; k < 3; k++)
            r[k] = 2.0 * nl * n[k] - l[k];
        return lobe(v[0] * r[0] + v[1] * r[1] + v[2] * r[2], ns);
    }
    double s[3] = {l[0] + v[0], l[1] + v[1], l[2] + v[2]};
    double len = sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]); /* |L + V| <= 2: no overflow */
    if (!(len > HALFWAY_EPS))
        return 0.0;
    return lobe((n[0] * s[0] + n[1] * s[1] + n[2] * s[2]) / len, ns);
}

/* does the segment o + t dir, 0 <= t <= tf, meet the box (lo, hi)? inv = 1/dir per
 * component (a zero component gives ±inf: the ray then stays in or out of that slab) */
static inline int crosses_box(const double *o, const double *inv, double tf, const double *lo,
                              const double *hi)
{
    double t0 = 0.0, t1 = tf;
    for (int k = 0; k < 3; k++) {
        if (isinf(inv[k])) {
            if (!(o[k] >= lo[k] && o[k] <= hi[k]))
                return 0;
            continue;
        }
        double a = (lo[k] - o[k]) * inv[k], c = (hi[k] - o[k]) * inv[k];
        if (a > c) {
            double tmp = a;
            a = c;
            c = tmp;
        }
        t0 = a > t0 ? a : t0;
        t1 = c < t1 ? c : t1;
        if (!(t0 <= t1))
            return 0;
    }
    return 1;
}

/* A box seen from a lamp q: the cone from q around the box's bounding sphere (centre c,
 * radius r padded by 2 eps). A segment from x to q can meet the box only if x - q lies in
 * the cone, (x - q).axis >= cos_half |x - q|, and |x - q| >= near; with q inside the
 * sphere every segment is tested. */
typedef struct {
    double axis[3], cos_half, near;
    int inside;
} box_cone;

static void box_cones(const double *q, const double *box, Py_ssize_t nb, double eps,
                      box_cone *out)
{
    for (Py_ssize_t b = 0; b < nb; b++) {
        const double *lo = box + 6 * b, *hi = lo + 3;
        double c[3], r2 = 0.0, d2 = 0.0;
        for (int k = 0; k < 3; k++) {
            c[k] = 0.5 * (lo[k] + hi[k]) - q[k];
            double h = 0.5 * (hi[k] - lo[k]);
            r2 += h * h;
            d2 += c[k] * c[k];
        }
        double r = sqrt(r2) + 2.0 * eps, d = sqrt(d2);
        out[b].inside = !(d > r) || !isfinite(d) || !isfinite(r);
        if (out[b].inside)
            continue;
        for (int k = 0; k < 3; k++)
            out[b].axis[k] = c[k] / d;
        out[b].cos_half = sqrt((d - r) * (d + r)) / d; /* cos asin(r/d) */
        out[b].near = d - r;
    }
}

/* twin.raycast.base.segment_rays for pairs a..b (hit ph[i], lamp q), with the viewer-side
 * geometric normal: origin x + s g (s = ±eps on the lamp's side), unit direction, tfar =
 * |q - origin| - eps, stored as float32 re-centred on c. No branches but the sign. */
static void shadow_rays(Py_ssize_t a, Py_ssize_t b, const int32_t *ph, const double *X,
                        const double *G, const double *q, double eps, const double *c,
                        float *o32, float *d32, float *t32)
{
    for (Py_ssize_t i = a; i < b; i++) {
        const double *x = X + 3 * ph[i], *g = G + 3 * ph[i];
        double vx = q[0] - x[0], vy = q[1] - x[1], vz = q[2] - x[2];
        double s = (g[0] * vx + g[1] * vy + g[2] * vz) >= 0 ? eps : -eps;
        double sx = s * g[0], sy = s * g[1], sz = s * g[2];
        double wx = vx - sx, wy = vy - sy, wz = vz - sz;
        double len = sqrt(wx * wx + wy * wy + wz * wz);
        double inv = 1.0 / (len > 0 ? len : 1.0);
        double tf = len - eps;
        float *o = o32 + 3 * i, *d = d32 + 3 * i;
        o[0] = (float)(x[0] + (sx - c[0]));
        o[1] = (float)(x[1] + (sy - c[1]));
        o[2] = (float)(x[2] + (sz - c[2]));
        d[0] = (float)(wx * inv);
        d[1] = (float)(wy * inv);
        d[2] = (float)(wz * inv);
        t32[i] = (float)(tf < FAR ? tf : FAR);
    }
}

/* gel_blocked(nh, occluded, t32, pair_hit, pair_lamp, x, g, lamp_pos, eps, boxes, out)
 *     -> k: the pairs i < nh that Embree found blocked (occluded 0 on a segment of t32 > 0)
 * and whose shadow segment (as shadow_rays builds it) meets one of the boxes (B, 2, 3) [m]
 * around the transmissive faces: out[0..k) (int64). Such a ray may be blocked by a gel
 * only; every other blocked ray is blocked by an opaque face. Per lamp and box a cone test
 * (squared, no root), then the slab test. */
static PyObject *gel_blocked(PyObject *self, PyObject *args)
{
    (void)self;
    Py_ssize_t nh;
    double eps;
    enum { OCC, T32, PH, PL, XB, GB, POS, BOX, OUTI, NB };
    Py_buffer B[NB] = {{0}};
    if (!PyArg_ParseTuple(args, "ny*y*y*y*y*y*y*dy*w*", &nh, &B[OCC], &B[T32], &B[PH], &B[PL],
                          &B[XB], &B[GB], &B[POS], &eps, &B[BOX], &B[OUTI]))
        return NULL;
    Py_ssize_t m = B[XB].len / 24, nl = B[POS].len / 24, nbox = B[BOX].len / 48;
    int good = nh >= 0 && twin_need(&B[OCC], nh, 4, "occluded") &&
               twin_need(&B[T32], nh, 4, "t32") && twin_need(&B[PH], nh, 4, "pair hits") &&
               twin_need(&B[PL], nh, 4, "pair lamps") && twin_need(&B[GB], 3 * m, 8, "g") &&
               twin_need(&B[OUTI], nh, 8, "out");
    if (!good) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "gel_blocked: nh < 0");
        release(B, NB);
        return NULL;
    }
    const int32_t *occ = B[OCC].buf, *ph = B[PH].buf, *pl = B[PL].buf;
    const float *t32 = B[T32].buf;
    const double *X = B[XB].buf, *G = B[GB].buf, *pos = B[POS].buf, *box = B[BOX].buf;
    int64_t *out = B[OUTI].buf;
    Py_ssize_t k = 0;
    int bad = 0;
    box_cone *cones = NULL;
    Py_BEGIN_ALLOW_THREADS
    if (nbox > 0 && nl > 0) {
        cones = malloc((size_t)(nl * nbox) * sizeof(box_cone));
        if (cones == NULL)
            bad = 2;
        else
            for (Py_ssize_t l = 0; l < nl; l++)
                box_cones(pos + 3 * l, box, nbox, eps, cones + l * nbox);
    }
    for (Py_ssize_t i = 0; i < nh && cones != NULL; i++) {
        if (!(occ[i] == 0 && t32[i] > 0))
            continue;
        int32_t p = ph[i], l = pl[i];
        if (p < 0 || p >= m || l < 0 || l >= nl) {
            bad = 1;
            break;
        }
        const double *x = X + 3 * p, *g = G + 3 * p, *q = pos + 3 * l;
        const box_cone *cl = cones + l * nbox;
        double v[3] = {q[0] - x[0], q[1] - x[1], q[2] - x[2]};
        double d2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        int cross = 0;
        for (Py_ssize_t b = 0; b < nbox && !cross; b++) {
            const box_cone *cn = cl + b;
            if (!cn->inside) {
                double along = -(v[0] * cn->axis[0] + v[1] * cn->axis[1] + v[2] * cn->axis[2]);
                if (!(along >= 0.0) || along * along < cn->cos_half * cn->cos_half * d2 ||
                    d2 < cn->near * cn->near)
                    continue;
            }
            double s = (g[0] * v[0] + g[1] * v[1] + g[2] * v[2]) >= 0 ? eps : -eps;
            double w[3] = {v[0] - s * g[0], v[1] - s * g[1], v[2] - s * g[2]};
            double len = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
            /* the segment as p0 + t w/|w|, 0 <= t <= tf; 1/(w/|w|) = |w|/w */
            double o64[3] = {x[0] + s * g[0], x[1] + s * g[1], x[2] + s * g[2]};
            double iw[3] = {len / w[0], len / w[1], len / w[2]};
            cross = crosses_box(o64, iw, len - eps, box + 6 * b, box + 6 * b + 3);
        }
        if (cross)
            out[k++] = i;
    }
    free(cones);
    Py_END_ALLOW_THREADS
    release(B, NB);
    if (bad == 2)
        return PyErr_NoMemory();
    if (bad) {
        PyErr_SetString(PyExc_ValueError, "gel_blocked: pair index out of range");
        return NULL;
    }
    return PyLong_FromSsize_t(k);
}

/* what the pairs pass reads of a batch of hits, and writes per pair */
typedef struct {
    Py_ssize_t m, nf, cap;
    const double *x, *n, *g, *d, *ks, *ns, *c;
    const int32_t *face;
    const uint8_t *fl;
    int phong;
    double eps;
    int32_t *ph, *pl;
    double *pe, *pg;
} pair_batch;

/* hits p0 .. p0 + nb that may be lit by lamp lp, the cheap tests without branches
 * (reflecting side, N.L > 0, the Warn kernel's front stage: behind the lamp, outside a hard
 * cone): their indices kp, N.(q - x) in kc and the kernel's geometry gm; returns how many */
static int front_block(const pair_batch *J, const twin_warn_lamp *lp, Py_ssize_t p0,
                       Py_ssize_t nb, twin_warn_geom *gm, int32_t *kp, double *kc)
{
    const double *q = lp->pos;
    int kept = 0;
    for (Py_ssize_t k = 0; k < nb; k++) {
        const Py_ssize_t p = p0 + k;
        const double *x = J->x + 3 * p, *nv = J->n + 3 * p;
        double cs = nv[0] * (q[0] - x[0]) + nv[1] * (q[1] - x[1]) + nv[2] * (q[2] - x[2]);
        kp[kept] = (int32_t)p;
        kc[kept] = cs;
        /* facing away; at the lamp itself v = 0: unlit */
        kept += ((J->fl[p] & H_OK) != 0) & (cs > 0) & twin_warn_front(lp, x, NULL, &gm[kept]);
    }
    return kept;
}

/* the pair of hit p (N.(q - x) = nq, front-stage geometry gm) and lamp l at E_perp = ep
 * [lx]: E = E_perp cos, and the specular term k_s s E_perp, written at pair index i */
static void store_pair(const pair_batch *J, const twin_warn_lamp *lp, const twin_warn_geom *gm,
                       int32_t p, double nq, int32_t l, double ep, Py_ssize_t i)
{
    const double *q = lp->pos, *x = J->x + 3 * p, *nv = J->n + 3 * p;
    double v[3] = {q[0] - x[0], q[1] - x[1], q[2] - x[2]};
    double d2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    /* |x - q| from the kernel's front stage, unless it floored d² at the lamp */
    double dist = gm->d2 == d2 ? gm->d : sqrt(d2), inv_dist = 1.0 / dist;
    double cs = nq * inv_dist;
    if (cs > 1.0)
        cs = 1.0;
    double spec = 0.0;
    int32_t f = J->face[p];
    if ((J->fl[p] & F_SHINY) && f >= 0 && f < J->nf && J->ks[f] > 0) {
        double L[3] = {v[0] * inv_dist, v[1] * inv_dist, v[2] * inv_dist};
        const double *dp = J->d + 3 * p;
        double V[3] = {-dp[0], -dp[1], -dp[2]};
        spec = J->ks[f] * specular(nv, L, V, J->ns[f], J->phong) * ep;
    }
    J->ph[i] = p;
    J->pl[i] = l;
    J->pe[i] = ep * cs;
    J->pg[i] = spec;
}

/* every lit pair of lamp l (output out_l) over the batch, appended at *np_, block by block:
 * the front tests gathered, then the Warn kernel's costly stage and the pair's terms on the
 * kept hits only; returns 0, or 2 when the pair buffers are full */
static int lamp_pairs(const pair_batch *J, const twin_warn_lamp *lp, int32_t l, double out_l,
                      Py_ssize_t *np_)
{
    for (Py_ssize_t p0 = 0; p0 < J->m; p0 += PAIR_BLOCK) {
        const Py_ssize_t nb = J->m - p0 < PAIR_BLOCK ? J->m - p0 : PAIR_BLOCK;
        twin_warn_geom gm[PAIR_BLOCK];
        int32_t kp[PAIR_BLOCK];
        double kc[PAIR_BLOCK];
        int kept = front_block(J, lp, p0, nb, gm, kp, kc);
        for (int j = 0; j < kept; j++) {
            double ep = twin_warn_tail(lp, &gm[j], 0) * out_l; /* E_perp [lx] */
            if (!(ep > 0))
                continue;
            if (*np_ >= J->cap)
                return 2;
            store_pair(J, lp, &gm[j], kp[j], kc[j], l, ep, (*np_)++);
        }
    }
    return 0;
}

enum { PX, PN, PG_, PD, PFACE, PFL, PPACK, PORD, POUT, PKS, PNS, PCEN, PPH, PPL, PPE, PPG,
       PO32, PD32, PT32, PLEND, PNB };

/* the sizes of pairs()'s buffers, checked against m hits, the lamps and the faces (a
 * Python error set and 0 when one is wrong) */
static int pairs_sizes_ok(Py_buffer *B, Py_ssize_t m, Py_ssize_t n_hard)
{
    Py_ssize_t nl = B[POUT].len / 8, nf = B[PKS].len / 8, cap = B[PPH].len / 4;
    int good = m >= 0 && n_hard >= 0 && n_hard <= nl && twin_need(&B[PX], 3 * m, 8, "x") &&
               twin_need(&B[PN], 3 * m, 8, "n") && twin_need(&B[PG_], 3 * m, 8, "g") &&
               twin_need(&B[PD], 3 * m, 8, "d") && twin_need(&B[PFACE], m, 4, "face") &&
               twin_need(&B[PFL], m, 1, "flags") &&
               twin_need(&B[PPACK], nl * TWIN_WARN_K, 8, "packed lamps") &&
               twin_need(&B[PORD], nl, 4, "order") &&
               twin_need(&B[PNS], nf, 8, "n_s") && twin_need(&B[PCEN], 3, 8, "center") &&
               twin_need(&B[PPL], cap, 4, "pair lamps") && twin_need(&B[PPE], cap, 8, "pair E") &&
               twin_need(&B[PPG], cap, 8, "pair spec") && twin_need(&B[PLEND], nl, 8, "lamp_end");
    if (good && n_hard > 0)
        good = twin_need(&B[PO32], 3 * cap, 4, "o32") && twin_need(&B[PD32], 3 * cap, 4, "d32") &&
               twin_need(&B[PT32], cap, 4, "t32");
    if (!good && !PyErr_Occurred())
        PyErr_SetString(PyExc_ValueError, "pairs: bad sizes");
    return good;
}

/* pairs(m, x, n, g, d, face, flags, packed, order, n_hard, output, ks, ns, phong, eps,
 *       center, out_hit, out_lamp, out_e, out_g, o32, d32, t32, lamp_end) -> n_pairs
 * packed (L, TWIN_WARN_K): the lamps (LampPack.packed), E_perp from warn_kernel.h at each
 * hit facing the lamp; order (L,) int32: the lamps in the order their pairs are written, the
 * first n_hard get float32 shadow rays (pair index = ray index). lamp_end (L,) int64: end of
 * each ordered lamp's pairs. */
static PyObject *pairs(PyObject *self, PyObject *args)
{
    (void)self;
    Py_ssize_t m, n_hard;
    int phong;
    double eps;
    Py_buffer B[PNB] = {{0}};
    if (!PyArg_ParseTuple(args, "ny*y*y*y*y*y*y*y*ny*y*y*idy*w*w*w*w*w*w*w*w*", &m, &B[PX],
                          &B[PN], &B[PG_], &B[PD], &B[PFACE], &B[PFL], &B[PPACK], &B[PORD],
                          &n_hard, &B[POUT], &B[PKS], &B[PNS], &phong, &eps, &B[PCEN], &B[PPH],
                          &B[PPL], &B[PPE], &B[PPG], &B[PO32], &B[PD32], &B[PT32], &B[PLEND]))
        return NULL;
    if (!pairs_sizes_ok(B, m, n_hard)) {
        release(B, PNB);
        return NULL;
    }
    Py_ssize_t nl = B[POUT].len / 8;
    const pair_batch J = {m, B[PKS].len / 8, B[PPH].len / 4, B[PX].buf, B[PN].buf, B[PG_].buf,
                          B[PD].buf, B[PKS].buf, B[PNS].buf, B[PCEN].buf, B[PFACE].buf,
                          B[PFL].buf, phong, eps, B[PPH].buf, B[PPL].buf, B[PPE].buf,
                          B[PPG].buf};
    const int32_t *order = B[PORD].buf;
    const double *packed = B[PPACK].buf, *output = B[POUT].buf;
    float *o32 = B[PO32].buf, *d32 = B[PD32].buf, *t32 = B[PT32].buf;
    int64_t *lend = B[PLEND].buf;
    Py_ssize_t np_ = 0;
    int bad = 0;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t oi = 0; oi < nl && !bad; oi++) {
        int32_t l = order[oi];
        twin_warn_lamp lp;
        if (l < 0 || l >= nl || !twin_warn_unpack(packed + (Py_ssize_t)l * TWIN_WARN_K, &lp) ||
            !twin_warn_bind(&lp, packed, (size_t)(B[PPACK].len / 8))) {
            bad = 1;
            break;
        }
        const Py_ssize_t start = np_;
        bad = lamp_pairs(&J, &lp, l, output[l], &np_);
        if (oi < n_hard) /* the float32 shadow rays of this lamp's pairs, in a loop of its own */
            shadow_rays(start, np_, J.ph, J.x, J.g, lp.pos, eps, J.c, o32, d32, t32);
        lend[oi] = np_;
    }
    Py_END_ALLOW_THREADS
    release(B, PNB);
    if (bad) {
        PyErr_SetString(PyExc_ValueError, bad == 1 ? "pairs: bad lamp index or packed lamp row"
                                                   : "pairs: pair buffers too small");
        return NULL;
    }
    return PyLong_FromSsize_t(np_);
}

/* ---------------------------------------------------------------- accumulate */

/* accumulate(m, row, face, flags, weight, rho, amb, rgb, n_pairs, pair_hit, pair_lamp, e,
 *            spec, n_hard, occluded, t32, grey, tint_pair, tint_vis, out)
 * out[row] += weight (rho (E_a + sum_l vis w_l rgb_l) + sum_l vis spec_l rgb_l) / pi, added
 * term by term (no per-pixel table). weight (m, 3) or empty (1). The visibility of pair i is
 * Embree's answer for i < n_hard (occluded int32: 0 blocked, on a segment of t32 > 0), else
 * grey[i] (empty: 1). tint_pair int64 (k,) are pairs seen through a gel (their visibility
 * above is 0) with RGB visibility tint_vis (k, 3). */
static PyObject *accumulate(PyObject *self, PyObject *args)
{
    (void)self;
    Py_ssize_t m, np_, nh;
    enum { ROW, FACE, FL, W, RHO, AMB, RGB, PH, PL, PE, PG, OCC, T32, GREY, TP, TV, OUTB, NB };
    Py_buffer B[NB] = {{0}};
    if (!PyArg_ParseTuple(args, "ny*y*y*y*y*y*y*ny*y*y*y*ny*y*y*y*y*w*", &m, &B[ROW], &B[FACE],
                          &B[FL], &B[W], &B[RHO], &B[AMB], &B[RGB], &np_, &B[PH], &B[PL],
                          &B[PE], &B[PG], &nh, &B[OCC], &B[T32], &B[GREY], &B[TP], &B[TV],
                          &B[OUTB]))
        return NULL;
    Py_ssize_t nf = B[RHO].len / 24, nl = B[RGB].len / 24, nrow = B[OUTB].len / 24;
    Py_ssize_t nt = B[TP].len / 8;
    int has_w = B[W].len > 0, has_g = B[GREY].len > 0;
    int good = m >= 0 && np_ >= 0 && nh >= 0 && nh <= np_ &&
               twin_need(&B[ROW], m, 8, "rows") && twin_need(&B[FACE], m, 4, "face") &&
               twin_need(&B[FL], m, 1, "flags") &&
               (!has_w || twin_need(&B[W], 3 * m, 8, "weight")) &&
               twin_need(&B[AMB], 3, 8, "ambient") && twin_need(&B[PH], np_, 4, "pair hits") &&
               twin_need(&B[PL], np_, 4, "pair lamps") && twin_need(&B[PE], np_, 8, "pair E") &&
               twin_need(&B[PG], np_, 8, "pair spec") &&
               twin_need(&B[OCC], nh, 4, "occluded") && twin_need(&B[T32], nh, 4, "t32") &&
               (!has_g || twin_need(&B[GREY], np_, 8, "grey")) &&
               twin_need(&B[TV], 3 * nt, 8, "tint vis");
    if (!good) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "accumulate: bad sizes");
        release(B, NB);
        return NULL;
    }
    const int64_t *row = B[ROW].buf, *tp = B[TP].buf;
    const int32_t *face = B[FACE].buf, *ph = B[PH].buf, *pl = B[PL].buf, *occ = B[OCC].buf;
    const uint8_t *fl = B[FL].buf;
    const float *t32 = B[T32].buf;
    const double *w = B[W].buf, *rho = B[RHO].buf, *amb = B[AMB].buf, *rgb = B[RGB].buf;
    const double *pe = B[PE].buf, *pg = B[PG].buf, *grey = B[GREY].buf, *tv = B[TV].buf;
    double *out = B[OUTB].buf;
    const double inv_pi = 1.0 / PI;
    int bad = 0;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t p = 0; p < m; p++) { /* ambient; checks every hit's face and row */
        int32_t f = face[p];
        int64_t rr = row[p];
        if (f < 0 || f >= nf || rr < 0 || rr >= nrow) {
            bad = 1;
            break;
        }
        if (!(fl[p] & H_OK))
            continue; /* a one-sided face seen from behind reflects nothing */
        const double *r = rho + 3 * f;
        double *o = out + 3 * rr;
        for (int k = 0; k < 3; k++) {
            double lum = r[k] * amb[k] * inv_pi;
            o[k] += has_w ? w[3 * p + k] * lum : lum;
        }
    }
    for (Py_ssize_t i = 0; i < np_ && !bad; i++) {
        double v = i < nh ? ((occ[i] == 0 && t32[i] > 0) ? 0.0 : 1.0)
                          : (has_g ? grey[i] : 1.0);
        if (v == 0.0)
            continue;
        int32_t p = ph[i], l = pl[i];
        if (p < 0 || p >= m || l < 0 || l >= nl) {
            bad = 1;
            break;
        }
        const double *c = rgb + 3 * l, *r = rho + 3 * face[p];
        double a = pe[i] * v, s = pg[i] * v;
        double *o = out + 3 * row[p];
        for (int k = 0; k < 3; k++) {
            double lum = (r[k] * a + s) * c[k] * inv_pi;
            o[k] += has_w ? w[3 * p + k] * lum : lum;
        }
    }
    for (Py_ssize_t j = 0; j < nt && !bad; j++) { /* through a gel: RGB visibility */
        int64_t i = tp[j];
        if (i < 0 || i >= np_ || ph[i] < 0 || ph[i] >= m || pl[i] < 0 || pl[i] >= nl) {
            bad = 1;
            break;
        }
        int32_t p = ph[i];
        const double *c = rgb + 3 * pl[i], *r = rho + 3 * face[p];
        double *o = out + 3 * row[p];
        for (int k = 0; k < 3; k++) {
            double lum = (r[k] * pe[i] + pg[i]) * tv[3 * j + k] * c[k] * inv_pi;
            o[k] += has_w ? w[3 * p + k] * lum : lum;
        }
    }
    Py_END_ALLOW_THREADS
    release(B, NB);
    if (bad) {
        PyErr_SetString(PyExc_ValueError, "accumulate: index out of range");
        return NULL;
    }
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"camera_rays", camera_rays, METH_VARARGS, "pinhole rays of pixels a..b (float64, float32)"},
    {"hits", hits, METH_VARARGS, "first hits -> points, normals, flags; writes depth"},
    {"pairs", pairs, METH_VARARGS, "lit pixel-lamp pairs: E, specular, float32 shadow rays"},
    {"gel_blocked", gel_blocked, METH_VARARGS, "blocked shadow rays that may pass a gel"},
    {"accumulate", accumulate, METH_VARARGS, "reflected luminance added into the image"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "shade",
                                    "Fused passes of the ray-traced preview (twin/render/native_path.py).",
                                    -1, methods, NULL, NULL, NULL, NULL};

/* K: the packed lamp row width this build reads (twin/native.py refuses a stale build) */
PyMODINIT_FUNC PyInit_shade(void)
{
    PyObject *m = PyModule_Create(&module);
    if (m && PyModule_AddIntConstant(m, "K", TWIN_WARN_K) < 0) Py_CLEAR(m);
    return m;
}
