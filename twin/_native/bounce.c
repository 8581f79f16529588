/* The bounce gather's path kernels (twin/bounce_native.py drives them between embreex calls).
 *
 * The numpy reference (twin/bounce.py: _meet, _onward; twin/paths.py) makes a dozen passes
 * over (M, 3) arrays per bounce, each a gather or scatter through the alive paths' indices.
 * Here each stage is one pass per path, in numpy's order of operations (IEEE, no
 * -ffast-math, no FMA contraction under -std=c11): the float32 rays of the alive paths,
 * the vertices where they meet a surface, the accumulation of each vertex's light, and the
 * next direction with its random numbers drawn from the path's own stream (the SplitMix64
 * chain of twin/streams.py, the same numbers as numpy). Every function releases the GIL.
 *
 *   cast_rays(o, d, alive, center, o32, d32)
 *       o, d (P, 3) f64, alive (M,) int64, center (3,) f64; o32, d32 (M, 3) f32:
 *       o32 = f32(o[alive] - center), d32 = f32(d[alive]).
 *
 *   meet(o, d, alive, prim, tfar, face_normals, two_sided, refl, trans,
 *        idx, x, dd, ns, rho, kt) -> m
 *       prim (M,) int32 from embreex INTERSECT (< 0: missed), tfar (M,) f32; per face
 *       face_normals, refl, trans (F, 3) f64, two_sided (F,) uint8. Writes the m paths that
 *       met a surface, in order: idx (their path indices), x = o + t d, dd = d, ns the
 *       normal of the side met, rho (0 on the back of a one-sided face) and kt.
 *
 *   gather(idx, beta, rho, e, acc, rcv, sums)
 *       add = beta[idx] rho e (M, 3): acc[idx] += add and sums[rcv[idx]] += add, in order.
 *
 *   onward(idx, x, dd, ns, rho, kt, roulette, state, sidx, j, eps, cutoff, beta, o, d,
 *          alive) -> n
 *       the numpy _onward for the m vertices of bounce j (roulette (M,) uint8 per vertex;
 *       state (P,) uint64 and sidx (P,) int64 each path's stream); writes the n paths still
 *       alive into alive (M,) int64.
 */
#include "common.h"

#include <math.h>
#include <stdint.h>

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

/* twin.streams.uniform_from(state, sample, dim) */
static inline double draw(uint64_t state, uint64_t sample, uint64_t dim)
{
    uint64_t h = mix(state + GOLDEN * sample);
    h = mix(h + GOLDEN * dim);
    return (double)(h >> 11) * (1.0 / 9007199254740992.0);
}

/* twin.paths.cosine_dirs for one normal n and one (u, v) */
static void cosine_dir(const double *n, double u, double v, double *out)
{
    const double ax = 2.0 * u - 1.0, ay = 2.0 * v - 1.0;
    const int big_x = fabs(ax) > fabs(ay);
    const double r = big_x ? ax : ay;
    double phi;
    if (big_x)
        phi = 0.25 * M_PI * ay / (ax == 0 ? 1 : ax);
    else
        phi = 0.5 * M_PI - 0.25 * M_PI * ax / (ay == 0 ? 1 : ay);
    if (ax == 0 && ay == 0)
        phi = 0.0;
    const double x = r * cos(phi), y = r * sin(phi);
    double zz = 1.0 - (x * x + y * y);
    zz = zz < 0.0 ? 0.0 : (zz > 1.0 ? 1.0 : zz);
    const double z = sqrt(zz);
    const double a0 = fabs(n[0]) > 0.9 ? 0.0 : 1.0, a1 = fabs(n[0]) > 0.9 ? 1.0 : 0.0;
    /* t = n x a with a2 = 0 */
    double t0 = n[1] * 0.0 - n[2] * a1, t1 = n[2] * a0 - n[0] * 0.0, t2 = n[0] * a1 - n[1] * a0;
    const double tn = sqrt(t0 * t0 + t1 * t1 + t2 * t2);
    t0 /= tn;
    t1 /= tn;
    t2 /= tn;
    const double b0 = n[1] * t2 - n[2] * t1, b1 = n[2] * t0 - n[0] * t2,
                 b2 = n[0] * t1 - n[1] * t0;
    out[0] = x * t0 + y * b0 + z * n[0];
    out[1] = x * t1 + y * b1 + z * n[1];
    out[2] = x * t2 + y * b2 + z * n[2];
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

static PyObject *meet(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer b[15];
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*y*y*y*y*w*w*w*w*w*w*", &b[0], &b[1], &b[2], &b[3],
                          &b[4], &b[5], &b[6], &b[7], &b[8], &b[9], &b[10], &b[11], &b[12],
                          &b[13], &b[14]))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t p = N3(b[0]), m = b[2].len / (Py_ssize_t)sizeof(int64_t);
    const Py_ssize_t f = N3(b[5]);
    if (!twin_need(&b[1], 3 * p, sizeof(double), "meet d") ||
        !twin_need(&b[3], m, sizeof(int32_t), "meet prim") ||
        !twin_need(&b[4], m, sizeof(float), "meet tfar") ||
        !twin_need(&b[6], f, 1, "meet two_sided") ||
        !twin_need(&b[7], 3 * f, sizeof(double), "meet refl") ||
        !twin_need(&b[8], 3 * f, sizeof(double), "meet trans") ||
        !twin_need(&b[9], m, sizeof(int64_t), "meet idx"))
        goto done;
    for (int k = 10; k < 15; k++)
        if (!twin_need(&b[k], 3 * m, sizeof(double), "meet out"))
            goto done;
    {
        const double *o = b[0].buf, *d = b[1].buf, *fn = b[5].buf, *refl = b[7].buf,
                     *trans = b[8].buf;
        const int64_t *al = b[2].buf;
        const int32_t *prim = b[3].buf;
        const float *tf = b[4].buf;
        const unsigned char *two = b[6].buf;
        int64_t *idx = b[9].buf;
        double *x = b[10].buf, *dd = b[11].buf, *ns = b[12].buf, *rho = b[13].buf,
               *kt = b[14].buf;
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
            const double t = (double)tf[i];
            const double *ng = fn + 3 * face, *dk = d + 3 * k;
            const int front = ng[0] * dk[0] + ng[1] * dk[1] + ng[2] * dk[2] < 0;
            const int seen = front | (two[face] != 0);
            idx[n] = k;
            for (int a = 0; a < 3; a++) {
                x[3 * n + a] = o[3 * k + a] + t * dk[a];
                dd[3 * n + a] = dk[a];
                ns[3 * n + a] = front ? ng[a] : -ng[a];
                rho[3 * n + a] = seen ? refl[3 * face + a] : 0.0;
                kt[3 * n + a] = trans[3 * face + a];
            }
            n++;
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "meet: face or path index out of range");
            goto done;
        }
        ret = PyLong_FromSsize_t(n);
    }
done:
    for (int k = 0; k < 15; k++)
        PyBuffer_Release(&b[k]);
    return ret;
}

static PyObject *gather(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer ib, bb, rb, eb, ab, cb, sb;
    if (!PyArg_ParseTuple(args, "y*y*y*y*w*y*w*", &ib, &bb, &rb, &eb, &ab, &cb, &sb))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t m = ib.len / (Py_ssize_t)sizeof(int64_t), p = N3(bb), nr = N3(sb);
    if (!twin_need(&rb, 3 * m, sizeof(double), "gather rho") ||
        !twin_need(&eb, 3 * m, sizeof(double), "gather e") ||
        !twin_need(&ab, 3 * p, sizeof(double), "gather acc") ||
        !twin_need(&cb, p, sizeof(int64_t), "gather rcv"))
        goto done;
    {
        const int64_t *idx = ib.buf, *rcv = cb.buf;
        const double *beta = bb.buf, *rho = rb.buf, *e = eb.buf;
        double *acc = ab.buf, *sums = sb.buf;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < m; i++) {
            const int64_t k = idx[i];
            if (k < 0 || k >= p || rcv[k] < 0 || rcv[k] >= nr) {
                bad = 1;
                break;
            }
            for (int a = 0; a < 3; a++) {
                const double add = beta[3 * k + a] * rho[3 * i + a] * e[3 * i + a];
                acc[3 * k + a] += add;
                sums[3 * rcv[k] + a] += add;
            }
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "gather: path or receiver index out of range");
            goto done;
        }
    }
    ret = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&ib);
    PyBuffer_Release(&bb);
    PyBuffer_Release(&rb);
    PyBuffer_Release(&eb);
    PyBuffer_Release(&ab);
    PyBuffer_Release(&cb);
    PyBuffer_Release(&sb);
    return ret;
}

/* one vertex of _onward: updates beta, o, d of path k; 1 if it lives on */
static int onward_one(const double *x, const double *dd, const double *ns, const double *rho,
                      const double *kt, int roulette, uint64_t st, uint64_t sample,
                      uint64_t dim0, double eps, double cutoff, double *beta, double *o,
                      double *d)
{
    const double kbar = (kt[0] + kt[1] + kt[2]) / 3.0, rbar = (rho[0] + rho[1] + rho[2]) / 3.0;
    const double pt = kbar > 0 ? kbar / (kbar + rbar > 0 ? kbar + rbar : 1.0) : 0.0;
    const int through = draw(st, sample, dim0) < pt;
    double w[3];
    for (int a = 0; a < 3; a++)
        w[a] = through ? kt[a] / (pt > 0 ? pt : 1.0) : rho[a] / (pt < 1 ? 1.0 - pt : 1.0);
    int live = 1;
    if (roulette) {
        double wm = w[0] > w[1] ? w[0] : w[1];
        wm = wm > w[2] ? wm : w[2];
        const double pr = wm < 1.0 ? wm : 1.0;
        live = draw(st, sample, dim0 + 1) < pr;
        for (int a = 0; a < 3; a++)
            w[a] = w[a] / (pr > 0 ? pr : 1.0);
    }
    double nd[3];
    cosine_dir(ns, draw(st, sample, dim0 + 2), draw(st, sample, dim0 + 3), nd);
    double bmax = -INFINITY;
    for (int a = 0; a < 3; a++) {
        beta[a] *= w[a];
        bmax = beta[a] > bmax ? beta[a] : bmax;
        d[a] = through ? dd[a] : nd[a];
        o[a] = x[a] + eps * (through ? dd[a] : ns[a]);
    }
    return live && bmax > cutoff;
}

static PyObject *onward(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer b[16];
    long long j;
    double eps, cutoff;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*y*y*y*y*Lddw*w*w*w*", &b[0], &b[1], &b[2], &b[3],
                          &b[4], &b[5], &b[6], &b[7], &b[8], &j, &eps, &cutoff, &b[9], &b[10],
                          &b[11], &b[12]))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t m = b[0].len / (Py_ssize_t)sizeof(int64_t);
    const Py_ssize_t p = b[7].len / (Py_ssize_t)sizeof(uint64_t);
    for (int k = 1; k < 6; k++)
        if (!twin_need(&b[k], 3 * m, sizeof(double), "onward vertex"))
            goto done;
    if (!twin_need(&b[6], m, 1, "onward roulette") ||
        !twin_need(&b[8], p, sizeof(int64_t), "onward sidx") ||
        !twin_need(&b[9], 3 * p, sizeof(double), "onward beta") ||
        !twin_need(&b[10], 3 * p, sizeof(double), "onward o") ||
        !twin_need(&b[11], 3 * p, sizeof(double), "onward d") ||
        !twin_need(&b[12], m, sizeof(int64_t), "onward alive"))
        goto done;
    {
        const int64_t *idx = b[0].buf, *sidx = b[8].buf;
        const double *x = b[1].buf, *dd = b[2].buf, *ns = b[3].buf, *rho = b[4].buf,
                     *kt = b[5].buf;
        const unsigned char *rr = b[6].buf;
        const uint64_t *state = b[7].buf;
        double *beta = b[9].buf, *o = b[10].buf, *d = b[11].buf;
        int64_t *alive = b[12].buf;
        const uint64_t dim0 = (uint64_t)(DIMS_PER_BOUNCE * j);
        Py_ssize_t n = 0;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < m; i++) {
            const int64_t k = idx[i];
            if (k < 0 || k >= p) {
                bad = 1;
                break;
            }
            if (onward_one(x + 3 * i, dd + 3 * i, ns + 3 * i, rho + 3 * i, kt + 3 * i, rr[i],
                           state[k], (uint64_t)sidx[k], dim0, eps, cutoff, beta + 3 * k,
                           o + 3 * k, d + 3 * k))
                alive[n++] = k;
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "onward: path index out of range");
            goto done;
        }
        ret = PyLong_FromSsize_t(n);
    }
done:
    for (int k = 0; k < 13; k++)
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

static PyObject *shadow_rays(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer xb, nb, eb, lb, cb, ob, db, t32b, tfb, vib, lib;
    Py_ssize_t a, b;
    double eps, far;
    if (!PyArg_ParseTuple(args, "y*y*y*y*nndy*dw*w*w*w*w*w*", &xb, &nb, &eb, &lb, &a, &b, &eps,
                          &cb, &far, &ob, &db, &t32b, &tfb, &vib, &lib))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t m = N3(xb), nl = N3(lb);
    const Py_ssize_t k_max = (b - a) * nl;
    if (a < 0 || b > m || a > b) {
        PyErr_SetString(PyExc_IndexError, "shadow_rays: vertex range out of bounds");
        goto done;
    }
    if (!twin_need(&nb, 3 * m, sizeof(double), "shadow_rays ns") ||
        !twin_need(&eb, m * nl, sizeof(double), "shadow_rays e") ||
        !twin_need(&cb, 3, sizeof(double), "shadow_rays center") ||
        !twin_need(&ob, 3 * k_max, sizeof(float), "shadow_rays o32") ||
        !twin_need(&db, 3 * k_max, sizeof(float), "shadow_rays d32") ||
        !twin_need(&t32b, k_max, sizeof(float), "shadow_rays t32") ||
        !twin_need(&tfb, k_max, sizeof(double), "shadow_rays tf") ||
        !twin_need(&vib, k_max, sizeof(int64_t), "shadow_rays vi") ||
        !twin_need(&lib, k_max, sizeof(int64_t), "shadow_rays li"))
        goto done;
    {
        const double *x = xb.buf, *ns = nb.buf, *e = eb.buf, *lp = lb.buf, *c = cb.buf;
        float *o = ob.buf, *d = db.buf, *t32 = t32b.buf;
        double *tf = tfb.buf;
        int64_t *vi = vib.buf, *li = lib.buf;
        Py_ssize_t k = 0;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t v = a; v < b; v++)
            for (Py_ssize_t l = 0; l < nl; l++) {
                if (!(e[v * nl + l] > 0))
                    continue;
                segment(x + 3 * v, ns + 3 * v, lp + 3 * l, eps, c, far, o + 3 * k, d + 3 * k,
                        t32 + k, tf + k);
                vi[k] = v;
                li[k] = l;
                k++;
            }
        Py_END_ALLOW_THREADS
        ret = PyLong_FromSsize_t(k);
    }
done:
    PyBuffer_Release(&xb);
    PyBuffer_Release(&nb);
    PyBuffer_Release(&eb);
    PyBuffer_Release(&lb);
    PyBuffer_Release(&cb);
    PyBuffer_Release(&ob);
    PyBuffer_Release(&db);
    PyBuffer_Release(&t32b);
    PyBuffer_Release(&tfb);
    PyBuffer_Release(&vib);
    PyBuffer_Release(&lib);
    return ret;
}

static PyObject *shade(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer vib, lib, rb, tfb, eb, cb, ob;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*y*w*", &vib, &lib, &rb, &tfb, &eb, &cb, &ob))
        return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t k = vib.len / (Py_ssize_t)sizeof(int64_t), nl = N3(cb), m = N3(ob);
    if (!twin_need(&lib, k, sizeof(int64_t), "shade li") ||
        !twin_need(&rb, k, sizeof(int32_t), "shade result") ||
        !twin_need(&tfb, k, sizeof(double), "shade tf") ||
        !twin_need(&eb, m * nl, sizeof(double), "shade e"))
        goto done;
    {
        const int64_t *vi = vib.buf, *li = lib.buf;
        const int32_t *r = rb.buf;
        const double *tf = tfb.buf, *e = eb.buf, *rgb = cb.buf;
        double *out = ob.buf;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < k; i++) {
            const int64_t v = vi[i], l = li[i];
            if (v < 0 || v >= m || l < 0 || l >= nl) {
                bad = 1;
                break;
            }
            const double t = (r[i] == 0 && tf[i] > 0) ? 0.0 : 1.0;
            const double ev = e[v * nl + l];
            for (int c = 0; c < 3; c++)
                out[3 * v + c] += (ev * rgb[3 * l + c]) * t;
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "shade: vertex or lamp index out of range");
            goto done;
        }
    }
    ret = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&vib);
    PyBuffer_Release(&lib);
    PyBuffer_Release(&rb);
    PyBuffer_Release(&tfb);
    PyBuffer_Release(&eb);
    PyBuffer_Release(&cb);
    PyBuffer_Release(&ob);
    return ret;
}

static PyMethodDef methods[] = {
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
    {"shadow_rays", shadow_rays, METH_VARARGS,
     "shadow_rays(x, ns, e, lamp_pos, a, b, eps, center, far, o32, d32, t32, tf, vi, li) -> k:"
     " the lit vertex-lamp pairs' float32 shadow rays (see bounce.c)"},
    {"shade", shade, METH_VARARGS,
     "shade(vi, li, result, tf, e, rgb, out): out[vi] += e[vi, li] rgb[li] where clear"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "bounce",
                                    "The bounce gather's path kernels (see bounce.c)", -1,
                                    methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_bounce(void) { return PyModule_Create(&module); }
