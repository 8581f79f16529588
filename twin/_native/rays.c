/* Shadow-ray construction for the Embree adapter (twin/raycast/embree.py).
 *
 * The numpy reference (twin/raycast/base.py segment_rays, the numpy branch of
 * EmbreeCaster.occluded_pairs) makes several passes over (n, 3) arrays: gather, difference
 * per column, re-centring, float64 -> float32, offsets. Here a pair query offsets and
 * re-centres each lamp and target once (recenter), then builds each pair's float32 ray in
 * one pass (pair_rays: a gather and a difference, four pairs per step); a segment query
 * builds each ray from its float64 inputs in registers (segment_rays). The operations are
 * numpy's, in numpy's order (IEEE, no -ffast-math, no FMA contraction under -std=c11), so
 * both paths give bit-identical rays. Every function releases the GIL while it loops, so
 * the adapter's worker threads build rays on both cores.
 *
 * Measured (benchmarks/fidelity.py --speed-only, 200k pairs, 16 triangles, one
 * thread): embreex traverses ~45 ns/ray; pair_rays costs ~2.5 ns/pair with its inputs in
 * cache and ~4 in the benchmark's loop, where the int64 pair indices come from memory.
 *
 *   recenter(points, dirs, eps, center, out)
 *       points (N, 3) f64, dirs (N, 3) f64 or None, eps [m], center (3,) f64 [m], out (N, 3)
 *       f32: out = f32((points + eps dirs) - center), the segment ends of a pair query
 *       offset and re-centred once per point (a lamp, a target), not once per pair.
 *
 *   pair_rays(starts32, ends32, start_idx, end_idx, out_o, out_d)
 *       starts32 (S, 3), ends32 (E, 3) f32 from recenter, start_idx/end_idx (n,) int64,
 *       out_o/out_d (n, 3) f32. Ray i runs from o = ends32[end_idx[i]] along
 *       d = starts32[start_idx[i]] - o (float32 difference, unnormalised: the segment is
 *       0 < t < 1). IndexError for an index outside [0, S) or [0, E).
 *
 *   segment_rays(points, normals, ends, eps, center, out_o, out_d, out_t, out_t32, far)
 *       points (P, 3) f64, normals (P, 3) f64 or None, ends (P, 3) or (1, 3) f64 [m],
 *       eps [m], center (3,) f64 [m]; out_o/out_d (P, 3) f32, out_t (P,) f64, out_t32 (P,)
 *       f32 or None (tfar capped at `far`, as Embree takes it). With v = q - p: without
 *       normals the ray starts eps along the unit segment and stops eps short of q
 *       (t = |v| - 2 eps); with normals it starts at p + eps sign(n.v) n (sign + for
 *       n.v >= 0) and t = |v - eps sign n| - eps. A zero-length segment gives t <= 0 (and
 *       d = 0 without normals: no division by zero).
 *
 *   blocked(result, out, tfar)
 *       result (n,) int32 from embreex OCCLUDED (0 blocked, -1 clear), out (n,) bool,
 *       tfar (n,) f64 or None: out = (result == 0) and (tfar > 0).
 *
 *   visible(result, out)
 *       out (n,) f64 = 0 where result == 0 (blocked), else 1: a pair's visibility [1].
 */
#include "common.h"

#include <math.h>
#include <stdint.h>
#if defined(__SSE2__)
#include <emmintrin.h> /* baseline on x86-64 */
#endif

/* Optional buffer argument: None -> has = 0 */
static int opt_buffer(PyObject *obj, Py_buffer *view, int writable, int *has)
{
    *has = 0;
    if (obj == Py_None)
        return 1;
    if (PyObject_GetBuffer(obj, view, writable ? PyBUF_WRITABLE : PyBUF_SIMPLE) < 0)
        return 0;
    *has = 1;
    return 1;
}

static PyObject *recenter(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer pb, cb, ob, db = {0};
    PyObject *dobj;
    double eps;
    if (!PyArg_ParseTuple(args, "y*Ody*w*", &pb, &dobj, &eps, &cb, &ob))
        return NULL;
    PyObject *ret = NULL;
    int has_d = 0;
    if (!opt_buffer(dobj, &db, 0, &has_d))
        goto done;
    const Py_ssize_t n = pb.len / (3 * (Py_ssize_t)sizeof(double));
    if ((has_d && !twin_need(&db, 3 * n, sizeof(double), "recenter dirs")) ||
        !twin_need(&cb, 3, sizeof(double), "recenter center") ||
        !twin_need(&ob, 3 * n, sizeof(float), "recenter out"))
        goto done;
    {
        const double *p = pb.buf, *dd = has_d ? db.buf : NULL, *c = cb.buf;
        float *o = ob.buf;
        Py_BEGIN_ALLOW_THREADS
        if (dd == NULL) {
            for (Py_ssize_t i = 0; i < 3 * n; i += 3) {
                o[i] = (float)(p[i] - c[0]);
                o[i + 1] = (float)(p[i + 1] - c[1]);
                o[i + 2] = (float)(p[i + 2] - c[2]);
            }
        } else {
            for (Py_ssize_t i = 0; i < 3 * n; i += 3) {
                o[i] = (float)((p[i] + eps * dd[i]) - c[0]);
                o[i + 1] = (float)((p[i + 1] + eps * dd[i + 1]) - c[1]);
                o[i + 2] = (float)((p[i + 2] + eps * dd[i + 2]) - c[2]);
            }
        }
        Py_END_ALLOW_THREADS
    }
    ret = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&pb);
    PyBuffer_Release(&cb);
    PyBuffer_Release(&ob);
    if (has_d)
        PyBuffer_Release(&db);
    return ret;
}

/* One pair, scalar: 0, or -1 for an index out of range */
static inline int pair_one(const float *s, const float *e, int64_t ia, int64_t ib,
                           Py_ssize_t ns, Py_ssize_t ne, float *op, float *dp)
{
    if ((uint64_t)ia >= (uint64_t)ns || (uint64_t)ib >= (uint64_t)ne)
        return -1;
    const float *sp = s + 3 * ia, *ep = e + 3 * ib;
    const float ox = ep[0], oy = ep[1], oz = ep[2];
    op[0] = ox;
    op[1] = oy;
    op[2] = oz;
    dp[0] = sp[0] - ox;
    dp[1] = sp[1] - oy;
    dp[2] = sp[2] - oz;
    return 0;
}

#if defined(__SSE2__)
/* The xyz of four 4-float rows (4th lane ignored) packed into three vectors: 12 floats */
static inline void pack3(__m128 r0, __m128 r1, __m128 r2, __m128 r3, __m128 *p)
{
    __m128 t = _mm_shuffle_ps(r0, r1, _MM_SHUFFLE(0, 0, 2, 2)); /* r0z r0z r1x r1x */
    p[0] = _mm_shuffle_ps(r0, t, _MM_SHUFFLE(2, 0, 1, 0));      /* r0x r0y r0z r1x */
    p[1] = _mm_shuffle_ps(r1, r2, _MM_SHUFFLE(1, 0, 2, 1));     /* r1y r1z r2x r2y */
    t = _mm_shuffle_ps(r2, r3, _MM_SHUFFLE(0, 0, 2, 2));        /* r2z r2z r3x r3x */
    p[2] = _mm_shuffle_ps(t, r3, _MM_SHUFFLE(2, 1, 2, 0));      /* r2z r3x r3y r3z */
}
#endif

static PyObject *pair_rays(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer st, en, si, ei, oo, od;
    if (!PyArg_ParseTuple(args, "y*y*y*y*w*w*", &st, &en, &si, &ei, &oo, &od))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t ns = st.len / (3 * (Py_ssize_t)sizeof(float));
    const Py_ssize_t ne = en.len / (3 * (Py_ssize_t)sizeof(float));
    const Py_ssize_t n = si.len / (Py_ssize_t)sizeof(int64_t);
    if (!twin_need(&ei, n, sizeof(int64_t), "pair_rays end_idx") ||
        !twin_need(&oo, 3 * n, sizeof(float), "pair_rays out_o") ||
        !twin_need(&od, 3 * n, sizeof(float), "pair_rays out_d"))
        goto done;
    {
        const float *s = st.buf, *e = en.buf;
        const int64_t *a = si.buf, *b = ei.buf;
        float *o = oo.buf, *d = od.buf;
        Py_ssize_t bad = -1, i = 0;
        Py_BEGIN_ALLOW_THREADS
#if defined(__SSE2__)
        /* Four pairs at a time: 4-float row loads (valid where the row's 4th float is inside
         * the buffer: the caller pads starts32/ends32 by one float), the four rays' xyz
         * packed into three 16-byte stores per output. A run of pairs with one start (one
         * lamp) reuses that start's packed triple. */
        const Py_ssize_t sf = st.len / (Py_ssize_t)sizeof(float),
                         ef = en.len / (Py_ssize_t)sizeof(float);
        const uint64_t sv = (uint64_t)(sf >= 4 ? (sf - 4) / 3 + 1 : 0),
                       ev = (uint64_t)(ef >= 4 ? (ef - 4) / 3 + 1 : 0); /* <= ns, ne */
        int64_t last = -1;
        __m128 sp3[3] = {_mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps()};
        for (; i + 4 <= n; i += 4) {
            const int64_t a0 = a[i], a1 = a[i + 1], a2 = a[i + 2], a3 = a[i + 3];
            const int64_t b0 = b[i], b1 = b[i + 1], b2 = b[i + 2], b3 = b[i + 3];
            const int ok = ((uint64_t)a0 < sv) & ((uint64_t)a1 < sv) & ((uint64_t)a2 < sv) &
                           ((uint64_t)a3 < sv) & ((uint64_t)b0 < ev) & ((uint64_t)b1 < ev) &
                           ((uint64_t)b2 < ev) & ((uint64_t)b3 < ev);
            if (!ok) {
                for (Py_ssize_t k = i; k < i + 4; k++)
                    if (pair_one(s, e, a[k], b[k], ns, ne, o + 3 * k, d + 3 * k) < 0) {
                        bad = k;
                        break;
                    }
                if (bad >= 0)
                    break;
                continue;
            }
            __m128 ep3[3];
            pack3(_mm_loadu_ps(e + 3 * b0), _mm_loadu_ps(e + 3 * b1), _mm_loadu_ps(e + 3 * b2),
                  _mm_loadu_ps(e + 3 * b3), ep3);
            if (!(a0 == last && a1 == last && a2 == last && a3 == last)) {
                pack3(_mm_loadu_ps(s + 3 * a0), _mm_loadu_ps(s + 3 * a1),
                      _mm_loadu_ps(s + 3 * a2), _mm_loadu_ps(s + 3 * a3), sp3);
                last = (a0 == a1 && a1 == a2 && a2 == a3) ? a0 : -1;
            }
            float *op = o + 3 * i, *dp = d + 3 * i;
            _mm_storeu_ps(op, ep3[0]);
            _mm_storeu_ps(op + 4, ep3[1]);
            _mm_storeu_ps(op + 8, ep3[2]);
            _mm_storeu_ps(dp, _mm_sub_ps(sp3[0], ep3[0]));
            _mm_storeu_ps(dp + 4, _mm_sub_ps(sp3[1], ep3[1]));
            _mm_storeu_ps(dp + 8, _mm_sub_ps(sp3[2], ep3[2]));
        }
#endif
        for (; bad < 0 && i < n; i++)
            if (pair_one(s, e, a[i], b[i], ns, ne, o + 3 * i, d + 3 * i) < 0)
                bad = i;
        Py_END_ALLOW_THREADS
        if (bad >= 0) {
            PyErr_Format(PyExc_IndexError,
                         "pair_rays: pair %zd has start index %lld of %zd, end index %lld of %zd",
                         bad, (long long)a[bad], ns, (long long)b[bad], ne);
            goto done;
        }
    }
    ret = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&st);
    PyBuffer_Release(&en);
    PyBuffer_Release(&si);
    PyBuffer_Release(&ei);
    PyBuffer_Release(&oo);
    PyBuffer_Release(&od);
    return ret;
}

static PyObject *segment_rays(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer pb, qb, cb, ob, db, tb, nb = {0}, t32b = {0};
    PyObject *nobj, *t32obj;
    double eps, far;
    if (!PyArg_ParseTuple(args, "y*Oy*dy*w*w*w*Od", &pb, &nobj, &qb, &eps, &cb, &ob, &db, &tb,
                          &t32obj, &far))
        return NULL;
    PyObject *ret = NULL;
    int has_n = 0, has_t32 = 0;
    if (!opt_buffer(nobj, &nb, 0, &has_n) || !opt_buffer(t32obj, &t32b, 1, &has_t32))
        goto done;
    const Py_ssize_t n = pb.len / (3 * (Py_ssize_t)sizeof(double));
    const Py_ssize_t nq = qb.len / (3 * (Py_ssize_t)sizeof(double));
    if (nq != n && nq != 1) {
        PyErr_Format(PyExc_ValueError, "segment_rays: %zd points but %zd ends", n, nq);
        goto done;
    }
    if ((has_n && !twin_need(&nb, 3 * n, sizeof(double), "segment_rays normals")) ||
        !twin_need(&cb, 3, sizeof(double), "segment_rays center") ||
        !twin_need(&ob, 3 * n, sizeof(float), "segment_rays out_o") ||
        !twin_need(&db, 3 * n, sizeof(float), "segment_rays out_d") ||
        !twin_need(&tb, n, sizeof(double), "segment_rays out_t") ||
        (has_t32 && !twin_need(&t32b, n, sizeof(float), "segment_rays out_t32")))
        goto done;
    {
        const double *p = pb.buf, *q = qb.buf, *nr = has_n ? nb.buf : NULL, *c = cb.buf;
        float *o = ob.buf, *d = db.buf, *t32 = has_t32 ? t32b.buf : NULL;
        double *t = tb.buf;
        const double c0 = c[0], c1 = c[1], c2 = c[2], two_eps = 2.0 * eps;
        const Py_ssize_t qstep = nq == n ? 3 : 0;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < n; i++) {
            const double *pp = p + 3 * i, *qq = q + qstep * i;
            const double px = pp[0], py = pp[1], pz = pp[2];
            double vx = qq[0] - px, vy = qq[1] - py, vz = qq[2] - pz;
            double sx, sy, sz, len, tf;
            if (nr == NULL) {
                len = sqrt(vx * vx + vy * vy + vz * vz);
                const double inv = 1.0 / (len > 0 ? len : 1.0);
                vx *= inv;
                vy *= inv;
                vz *= inv;
                sx = eps * vx;
                sy = eps * vy;
                sz = eps * vz;
                tf = len - two_eps;
            } else {
                const double *nn = nr + 3 * i;
                const double nx = nn[0], ny = nn[1], nz = nn[2];
                const double s = (nx * vx + ny * vy + nz * vz >= 0) ? eps : -eps;
                sx = s * nx;
                sy = s * ny;
                sz = s * nz;
                vx -= sx;
                vy -= sy;
                vz -= sz;
                len = sqrt(vx * vx + vy * vy + vz * vz);
                const double inv = 1.0 / (len > 0 ? len : 1.0);
                vx *= inv;
                vy *= inv;
                vz *= inv;
                tf = len - eps;
            }
            float *op = o + 3 * i, *dp = d + 3 * i;
            op[0] = (float)(px + (sx - c0));
            op[1] = (float)(py + (sy - c1));
            op[2] = (float)(pz + (sz - c2));
            dp[0] = (float)vx;
            dp[1] = (float)vy;
            dp[2] = (float)vz;
            t[i] = tf;
            if (t32 != NULL)
                t32[i] = (float)(tf > far ? far : tf); /* NaN stays NaN, as np.minimum */
        }
        Py_END_ALLOW_THREADS
    }
    ret = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&pb);
    PyBuffer_Release(&qb);
    PyBuffer_Release(&cb);
    PyBuffer_Release(&ob);
    PyBuffer_Release(&db);
    PyBuffer_Release(&tb);
    if (has_n)
        PyBuffer_Release(&nb);
    if (has_t32)
        PyBuffer_Release(&t32b);
    return ret;
}

static PyObject *blocked(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer rb, ob, tb = {0};
    PyObject *tobj;
    if (!PyArg_ParseTuple(args, "y*w*O", &rb, &ob, &tobj))
        return NULL;
    PyObject *ret = NULL;
    int has_t = 0;
    if (!opt_buffer(tobj, &tb, 0, &has_t))
        goto done;
    const Py_ssize_t n = rb.len / (Py_ssize_t)sizeof(int32_t);
    if (!twin_need(&ob, n, 1, "blocked out") ||
        (has_t && !twin_need(&tb, n, sizeof(double), "blocked tfar")))
        goto done;
    {
        const int32_t *r = rb.buf;
        const double *t = has_t ? tb.buf : NULL;
        unsigned char *out = ob.buf;
        Py_BEGIN_ALLOW_THREADS
        if (t == NULL) {
            for (Py_ssize_t i = 0; i < n; i++)
                out[i] = r[i] == 0;
        } else {
            for (Py_ssize_t i = 0; i < n; i++)
                out[i] = (r[i] == 0) & (t[i] > 0);
        }
        Py_END_ALLOW_THREADS
    }
    ret = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&rb);
    PyBuffer_Release(&ob);
    if (has_t)
        PyBuffer_Release(&tb);
    return ret;
}

static PyObject *visible(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer rb, ob;
    if (!PyArg_ParseTuple(args, "y*w*", &rb, &ob))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t n = rb.len / (Py_ssize_t)sizeof(int32_t);
    if (!twin_need(&ob, n, sizeof(double), "visible out"))
        goto done;
    {
        const int32_t *r = rb.buf;
        double *out = ob.buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < n; i++)
            out[i] = r[i] == 0 ? 0.0 : 1.0;
        Py_END_ALLOW_THREADS
    }
    ret = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&rb);
    PyBuffer_Release(&ob);
    return ret;
}

static PyMethodDef methods[] = {
    {"recenter", recenter, METH_VARARGS,
     "recenter(points, dirs|None, eps, center, out): out = f32((points + eps dirs) - center)"},
    {"pair_rays", pair_rays, METH_VARARGS,
     "pair_rays(starts32, ends32, start_idx, end_idx, out_o, out_d): float32 rays from "
     "ends32[end_idx] toward starts32[start_idx] (see rays.c)"},
    {"segment_rays", segment_rays, METH_VARARGS,
     "segment_rays(points, normals|None, ends, eps, center, out_o, out_d, out_t, out_t32|None,"
     " far): offset shadow rays as twin.raycast.base.segment_rays, float32 (see rays.c)"},
    {"blocked", blocked, METH_VARARGS,
     "blocked(result, out, tfar|None): out = (result == 0) & (tfar > 0)"},
    {"visible", visible, METH_VARARGS,
     "visible(result, out): out (float64) = 0 where result == 0 (blocked), else 1"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "rays",
                                    "Shadow-ray construction (see rays.c)", -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_rays(void) { return PyModule_Create(&module); }
