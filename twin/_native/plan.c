/* The planner's beam-shaping factors and their knob derivatives in C (twin/plan/shape.py).
 *
 * A movable lamp's column is its unshaped light times the factors of the shaping the planner
 * may move: cone × door window in x × in y × flap window in x × y × z (twin.plan.shape, whose
 * numpy ShapeStack.__call__ is the reference path; the formulas are in its Notes). One pass
 * per (lamp, probe) pair computes the factors, their product and, per knob of the lamp, the
 * derivative of the column with respect to that knob: the product of the other factors
 * times the derivative of the knob's own factor.
 *
 * twin._native.plan.shape(views, params, knob_lamp, knob_slot, col, out, M, P, K)
 *   views (7, M, P): base [lx per unit output], gamma [rad], ax, ay [rad], x, y, z [m];
 *   params (M, PLAN_K): see the PLAN_* columns below;
 *   knob_lamp (K,) lamp index of each knob (knobs grouped lamp by lamp), knob_slot (K,) its
 *     slot (SLOT_* below), as float64 holding exact integers;
 *   col (M, P) the columns; out (K, P) the derivatives ∂col[lamp of k]/∂θ_k (K = 0: none).
 * C-contiguous float64 buffers; the GIL is released while computing.
 */
#include "common.h"

#include <math.h>

enum { /* columns of one lamp's parameter row */
       PLAN_HAS_CONE = 0, PLAN_HAS_DOORS, PLAN_HAS_FLAPS,
       PLAN_CONE,         /* δ [rad] */
       PLAN_CONE_W0,      /* edge width before the δ cap, max(cone_soft, soften) [rad] */
       PLAN_CONE_W,       /* edge width min(w0, δ) [rad]; 0 = hard */
       PLAN_DOOR_W,       /* [rad]; 0 = hard */
       PLAN_FLAP_W,       /* [m]; 0 = hard */
       PLAN_DOORS,        /* 4: x_min, x_max, y_min, y_max [rad] (±inf: open) */
       PLAN_FLAPS = PLAN_DOORS + 4, /* 6: x_min … z_max [m] (±inf: open) */
       PLAN_K = PLAN_FLAPS + 6 };

/* knob slots: 0 the cone, 1..4 the door limits, 5..10 the flap limits; the factor group of
 * slot s is GROUP_OF[s]: 0 cone, 1 doors x, 2 doors y, 3 flaps x, 4 flaps y, 5 flaps z */
enum { N_SLOTS = 11, N_GROUPS = 6, VIEWS = 7 };
static const int GROUP_OF[N_SLOTS] = {0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5};

/* S(t) = 3t² − 2t³ on t clipped to [0, 1], and S'(t) = 6t(1 − t) */
static inline double smooth(double t, double *ds)
{
    t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
    *ds = 6.0 * t * (1.0 - t);
    return t * t * (3.0 - 2.0 * t);
}

/* twin.plan.shape._window for one value: the factor, ∂/∂lo and ∂/∂hi */
static inline double window(double v, double lo, double hi, double w, double *dlo,
                            double *dhi)
{
    *dlo = *dhi = 0.0;
    if (!(w > 0.0)) return (v >= lo && v <= hi) ? 1.0 : 0.0;
    double a = 1.0, da = 0.0, b = 1.0, db = 0.0;
    if (isfinite(lo)) a = smooth((v - lo) / w, &da);
    if (isfinite(hi)) b = smooth((hi - v) / w, &db);
    *dlo = -da / w * b;
    *dhi = a * db / w;
    return a * b;
}

/* The six factors of one pair and the derivative of each slot's own factor; 0 as soon as a
 * factor is 0 (then every derivative is 0 too: S(t) = 0 only where S'(t) = 0, and a window
 * a·b = 0 has a = 0 with ∂/∂lo = ∂/∂hi = 0, or the same for b), else 1. */
static inline int factors(const double *prm, double gamma, double ax, double ay,
                          const double xyz[3], double f[N_GROUPS], double dslot[N_SLOTS])
{
    for (int g = 0; g < N_GROUPS; g++) f[g] = 1.0;
    for (int s = 0; s < N_SLOTS; s++) dslot[s] = 0.0;
    if (prm[PLAN_HAS_CONE] != 0.0) {
        const double cone = prm[PLAN_CONE], w0 = prm[PLAN_CONE_W0], w = prm[PLAN_CONE_W];
        if (w > 0.0) {
            double ds;
            f[0] = smooth((cone - gamma) / w, &ds);
            /* t = (δ − γ)/w with w = min(w0, δ): dt/dδ = 1/w − [w0 > δ] (δ − γ)/w² */
            dslot[0] = ds * (1.0 / w - (w0 > cone ? (cone - gamma) / (w * w) : 0.0));
        } else {
            f[0] = gamma <= cone ? 1.0 : 0.0;
        }
        if (f[0] == 0.0) return 0;
    }
    if (prm[PLAN_HAS_DOORS] != 0.0) {
        const double *d = prm + PLAN_DOORS, w = prm[PLAN_DOOR_W];
        f[1] = window(ax, d[0], d[1], w, &dslot[1], &dslot[2]);
        if (f[1] == 0.0) return 0;
        f[2] = window(ay, d[2], d[3], w, &dslot[3], &dslot[4]);
        if (f[2] == 0.0) return 0;
    }
    if (prm[PLAN_HAS_FLAPS] != 0.0) {
        const double *l = prm + PLAN_FLAPS, w = prm[PLAN_FLAP_W];
        for (int a = 0; a < 3; a++) {
            f[3 + a] = window(xyz[a], l[2 * a], l[2 * a + 1], w, &dslot[5 + 2 * a],
                              &dslot[6 + 2 * a]);
            if (f[3 + a] == 0.0) return 0;
        }
    }
    return 1;
}

/* one lamp over every probe: its column, and the derivative rows of its knobs k0..k1−1 */
static void lamp_pass(const double *views, size_t m, size_t j, size_t n_p, const double *prm,
                      const int *slot, size_t k0, size_t k1, double *col, double *out)
{
    const double *base = views + (0 * m + j) * n_p, *gam = views + (1 * m + j) * n_p;
    const double *ax = views + (2 * m + j) * n_p, *ay = views + (3 * m + j) * n_p;
    const double *vx = views + (4 * m + j) * n_p, *vy = views + (5 * m + j) * n_p;
    const double *vz = views + (6 * m + j) * n_p;
    double *c = col + j * n_p;
    for (size_t p = 0; p < n_p; p++) {
        double f[N_GROUPS], ds[N_SLOTS], pre[N_GROUPS + 1], suf[N_GROUPS + 1];
        const double xyz[3] = {vx[p], vy[p], vz[p]};
        if (base[p] == 0.0 || !factors(prm, gam[p], ax[p], ay[p], xyz, f, ds)) {
            c[p] = 0.0; /* no light reaches the probe: the column and its derivatives are 0 */
            for (size_t k = k0; k < k1; k++) out[k * n_p + p] = 0.0;
            continue;
        }
        /* products of the factors before and after each group */
        pre[0] = base[p];
        for (int g = 0; g < N_GROUPS; g++) pre[g + 1] = pre[g] * f[g];
        suf[N_GROUPS] = 1.0;
        for (int g = N_GROUPS - 1; g >= 0; g--) suf[g] = suf[g + 1] * f[g];
        c[p] = pre[N_GROUPS];
        for (size_t k = k0; k < k1; k++) {
            const int s = slot[k - k0], g = GROUP_OF[s];
            out[k * n_p + p] = pre[g] * suf[g + 1] * ds[s];
        }
    }
}

static int knob_plan(const double *kl, const double *ks, Py_ssize_t n_k, Py_ssize_t m,
                     int *slot, Py_ssize_t *start)
{
    /* start[j] .. start[j + 1]: the knobs of lamp j (they come lamp by lamp) */
    Py_ssize_t k = 0;
    for (Py_ssize_t j = 0; j < m; j++) {
        start[j] = k;
        while (k < n_k && kl[k] == (double)j) k++;
    }
    start[m] = k;
    if (k != n_k) {
        PyErr_SetString(PyExc_ValueError, "shape: knobs must come lamp by lamp, lamps < M");
        return 0;
    }
    for (Py_ssize_t i = 0; i < n_k; i++) {
        if (!(ks[i] >= 0.0 && ks[i] < N_SLOTS) || ks[i] != floor(ks[i])) {
            PyErr_Format(PyExc_ValueError, "shape: knob %zd has no slot %g", i, ks[i]);
            return 0;
        }
        slot[i] = (int)ks[i];
    }
    return 1;
}

static PyObject *plan_shape(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer vw = {0}, prm = {0}, kl = {0}, ks = {0}, col = {0}, out = {0};
    PyObject *ret = NULL;
    Py_ssize_t m, n_p, n_k;
    int *slot = NULL;
    Py_ssize_t *start = NULL;
    if (!PyArg_ParseTuple(args, "y*y*y*y*w*w*nnn:shape", &vw, &prm, &kl, &ks, &col, &out, &m,
                          &n_p, &n_k))
        return NULL;
    if (m < 0 || n_p < 0 || n_k < 0) {
        PyErr_SetString(PyExc_ValueError, "shape: negative size");
        goto done;
    }
    if (!twin_need(&vw, VIEWS * m * n_p, sizeof(double), "shape: views") ||
        !twin_need(&prm, PLAN_K * m, sizeof(double), "shape: params") ||
        !twin_need(&kl, n_k, sizeof(double), "shape: knob_lamp") ||
        !twin_need(&ks, n_k, sizeof(double), "shape: knob_slot") ||
        !twin_need(&col, m * n_p, sizeof(double), "shape: col") ||
        !twin_need(&out, n_k * n_p, sizeof(double), "shape: out"))
        goto done;
    slot = PyMem_Malloc((size_t)(n_k + 1) * sizeof *slot);
    start = PyMem_Malloc((size_t)(m + 1) * sizeof *start);
    if (!slot || !start) {
        PyErr_NoMemory();
        goto done;
    }
    if (!knob_plan(kl.buf, ks.buf, n_k, m, slot, start)) goto done;
    const double *views = vw.buf, *params = prm.buf;
    double *c = col.buf, *o = out.buf;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t j = 0; j < m; j++)
        lamp_pass(views, (size_t)m, (size_t)j, (size_t)n_p, params + j * PLAN_K,
                  slot + start[j], (size_t)start[j], (size_t)start[j + 1], c, o);
    Py_END_ALLOW_THREADS
    ret = Py_NewRef(Py_None);
done:
    PyMem_Free(slot);
    PyMem_Free(start);
    PyBuffer_Release(&vw);
    PyBuffer_Release(&prm);
    PyBuffer_Release(&kl);
    PyBuffer_Release(&ks);
    PyBuffer_Release(&col);
    PyBuffer_Release(&out);
    return ret;
}

/* LU with partial pivoting of the n × n matrix a (row-major, overwritten) and the solve of
 * a y = b in place; 0 when a pivot is exactly zero or not finite (numpy.linalg.solve raises) */
static int lu_solve(double *a, double *b, int n)
{
    for (int k = 0; k < n; k++) {
        int piv = k;
        double best = fabs(a[k * n + k]);
        for (int i = k + 1; i < n; i++)
            if (fabs(a[i * n + k]) > best) best = fabs(a[i * n + k]), piv = i;
        if (!(best > 0.0) || !isfinite(best)) return 0;
        if (piv != k) {
            for (int j = 0; j < n; j++) {
                double t = a[k * n + j];
                a[k * n + j] = a[piv * n + j];
                a[piv * n + j] = t;
            }
            double t = b[k];
            b[k] = b[piv];
            b[piv] = t;
        }
        for (int i = k + 1; i < n; i++) {
            const double f = a[i * n + k] / a[k * n + k];
            if (f == 0.0) continue;
            for (int j = k + 1; j < n; j++) a[i * n + j] -= f * a[k * n + j];
            b[i] -= f * b[k];
        }
    }
    for (int i = n - 1; i >= 0; i--) {
        double v = b[i];
        for (int j = i + 1; j < n; j++) v -= a[i * n + j] * b[j];
        b[i] = v / a[i * n + i];
    }
    return 1;
}

/* twin.plan.solve.box_qp (the numpy reference): argmin over lb ≤ x ≤ ub of ½ xᵀG x − cᵀx by
 * a primal active-set method; state 0 free, −1 at lb, +1 at ub; work holds n² + 4n doubles
 * and n ints. Returns 1 when it converged, 0 when not (or a singular free block). */
static int box_qp_run(const double *G, const double *c, const double *lb, const double *ub,
                      double *x, int n, int max_iter, double *work, int *state)
{
    double *A = work, *y = work + n * n, *g = y + n, *xf = g + n;
    int *F = (int *)(xf + n);
    double tol_c = 0.0, tol_g = 0.0;
    for (int i = 0; i < n; i++) {
        x[i] = x[i] < lb[i] ? lb[i] : (x[i] > ub[i] ? ub[i] : x[i]);
        state[i] = x[i] <= lb[i] ? -1 : (x[i] >= ub[i] ? 1 : 0);
        if (fabs(c[i]) > tol_c) tol_c = fabs(c[i]);
        for (int j = 0; j < n; j++)
            if (fabs(G[i * n + j]) > tol_g) tol_g = fabs(G[i * n + j]);
    }
    double tol = 1.0;
    if (tol_c > tol) tol = tol_c;
    if (tol_g > tol) tol = tol_g;
    tol *= 1e-13;
    for (int it = 0; it < max_iter; it++) {
        int nf = 0;
        for (int i = 0; i < n; i++)
            if (state[i] == 0) F[nf++] = i;
        if (nf) {
            for (int a = 0; a < nf; a++) {
                double rhs = c[F[a]];
                for (int j = 0; j < n; j++)
                    if (state[j] != 0) rhs -= G[F[a] * n + j] * x[j];
                y[a] = rhs;
                xf[a] = x[F[a]];
                for (int b = 0; b < nf; b++) A[a * nf + b] = G[F[a] * n + F[b]];
            }
            if (!lu_solve(A, y, nf)) return 0;
            int out = 0;
            for (int a = 0; a < nf; a++)
                if (y[a] < lb[F[a]] || y[a] > ub[F[a]]) out = 1;
            if (out) { /* step back to the first bound crossed, which becomes active */
                int jb = 0, at_lo = 1;
                double best = INFINITY;
                for (int a = 0; a < nf; a++) {
                    const double st = y[a] - xf[a];
                    const double a_lo = st < 0 ? (lb[F[a]] - xf[a]) / st : INFINITY;
                    const double a_hi = st > 0 ? (ub[F[a]] - xf[a]) / st : INFINITY;
                    const double m = a_lo < a_hi ? a_lo : a_hi;
                    if (m < best) best = m, jb = a, at_lo = a_lo <= a_hi;
                }
                double t = best > 0.0 ? best : 0.0;
                t = t < 1.0 ? t : 1.0;
                for (int a = 0; a < nf; a++) x[F[a]] = xf[a] + t * (y[a] - xf[a]);
                const int k = F[jb];
                x[k] = at_lo ? lb[k] : ub[k];
                state[k] = at_lo ? -1 : 1;
                continue;
            }
            for (int a = 0; a < nf; a++) x[F[a]] = y[a];
        }
        int kbest = -1;
        double score = 0.0;
        for (int i = 0; i < n; i++) {
            double v = -c[i];
            for (int j = 0; j < n; j++) v += G[i * n + j] * x[j];
            g[i] = v;
            const double sc = (state[i] < 0 && v < -tol) ? -v : ((state[i] > 0 && v > tol) ? v : 0.0);
            if (sc > score) score = sc, kbest = i;
        }
        if (n == 0 || kbest < 0) return 1;
        state[kbest] = 0;
    }
    return 0;
}

static PyObject *plan_box_qp(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer Gb = {0}, cb = {0}, lbb = {0}, ubb = {0}, xb = {0};
    Py_ssize_t n;
    int max_iter;
    PyObject *ret = NULL;
    double *work = NULL;
    int *state = NULL;
    if (!PyArg_ParseTuple(args, "y*y*y*y*w*ni:box_qp", &Gb, &cb, &lbb, &ubb, &xb, &n, &max_iter))
        return NULL;
    if (n < 0 || n > 100000) {
        PyErr_SetString(PyExc_ValueError, "box_qp: bad size");
        goto done;
    }
    if (!twin_need(&Gb, n * n, sizeof(double), "box_qp: G") ||
        !twin_need(&cb, n, sizeof(double), "box_qp: c") ||
        !twin_need(&lbb, n, sizeof(double), "box_qp: lb") ||
        !twin_need(&ubb, n, sizeof(double), "box_qp: ub") ||
        !twin_need(&xb, n, sizeof(double), "box_qp: x"))
        goto done;
    work = PyMem_Malloc(((size_t)n * (size_t)n + 4 * (size_t)n + 1) * sizeof(double));
    state = PyMem_Malloc(((size_t)n + 1) * sizeof(int));
    if (!work || !state) {
        PyErr_NoMemory();
        goto done;
    }
    int ok;
    Py_BEGIN_ALLOW_THREADS
    ok = box_qp_run(Gb.buf, cb.buf, lbb.buf, ubb.buf, xb.buf, (int)n, max_iter, work, state);
    Py_END_ALLOW_THREADS
    ret = PyBool_FromLong(ok);
done:
    PyMem_Free(work);
    PyMem_Free(state);
    PyBuffer_Release(&Gb);
    PyBuffer_Release(&cb);
    PyBuffer_Release(&lbb);
    PyBuffer_Release(&ubb);
    PyBuffer_Release(&xb);
    return ret;
}

static PyMethodDef methods[] = {
    {"shape", plan_shape, METH_VARARGS,
     "shape(views, params, knob_lamp, knob_slot, col, out, M, P, K): the planner's shaped "
     "columns col (M, P) and their knob derivatives out (K, P); see twin/_native/plan.c."},
    {"box_qp", plan_box_qp, METH_VARARGS,
     "box_qp(G, c, lb, ub, x, n, max_iter) -> bool: argmin over lb <= x <= ub of "
     "x'Gx/2 - c'x into x (in: the start), True when it converged (twin.plan.solve.box_qp)."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "plan",
                                    "The planner's beam-shaping factors (see plan.c).", -1,
                                    methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_plan(void)
{
    PyObject *m = PyModule_Create(&module);
    if (m && (PyModule_AddIntConstant(m, "K", PLAN_K) < 0 ||
              PyModule_AddIntConstant(m, "SLOTS", N_SLOTS) < 0))
        Py_CLEAR(m);
    return m;
}
