/* The Warn illuminance kernel in C: one fused pass per (target, lamp) pair.
 *
 * twin._native.warn.unit(points, normals, params, out) fills out (T, L) with the
 * illuminance [lx] per unit output of each lamp at each point, as the numpy kernel of
 * twin/direct.py does (the per-pair model is twin/_native/warn_kernel.h). The Python
 * wrapper (twin.direct._kernel) passes C-contiguous float64 arrays:
 *   points (T, 3) [m]; normals (T, 3) unit vectors or None (normal incidence);
 *   params (L', TWIN_WARN_K), L' >= L = LampPack.packed (the rows past L hold the lamps'
 *   intensity tables); out (T, L), written row by row.
 * Targets outer, lamps inner, so each target's row of out is written contiguously and the
 * lamps' parameters stay in L1. The GIL is released while computing.
 */
#include "common.h"
#include "warn_kernel.h"

static PyObject *warn_unit(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer pts = {0}, prm = {0}, out = {0}, nrm = {0};
    PyObject *nrm_obj;
    Py_ssize_t n_t, n_l;
    PyObject *ret = NULL;
    twin_warn_lamp *lamps = NULL;
    if (!PyArg_ParseTuple(args, "y*Oy*w*nn:unit", &pts, &nrm_obj, &prm, &out, &n_t, &n_l))
        return NULL;
    int has_n = nrm_obj != Py_None;
    if (has_n && PyObject_GetBuffer(nrm_obj, &nrm, PyBUF_SIMPLE) < 0) goto done;
    if (n_t < 0 || n_l < 0) {
        PyErr_SetString(PyExc_ValueError, "unit: negative size");
        goto done;
    }
    if (!twin_need(&pts, 3 * n_t, sizeof(double), "unit: points") ||
        (has_n && !twin_need(&nrm, 3 * n_t, sizeof(double), "unit: normals")) ||
        !twin_need(&prm, TWIN_WARN_K * n_l, sizeof(double), "unit: params") ||
        !twin_need(&out, n_t * n_l, sizeof(double), "unit: out"))
        goto done;
    if (n_t == 0 || n_l == 0) {
        ret = Py_NewRef(Py_None);
        goto done;
    }
    lamps = PyMem_Malloc((size_t)n_l * sizeof *lamps);
    if (!lamps) {
        PyErr_NoMemory();
        goto done;
    }
    const double *row = prm.buf;
    for (Py_ssize_t k = 0; k < n_l; k++) {
        if (!twin_warn_unpack(row + k * TWIN_WARN_K, &lamps[k])) {
            PyErr_Format(PyExc_ValueError, "unit: lamp %zd has invalid feature flags", k);
            goto done;
        }
        if (!twin_warn_bind(&lamps[k], row, (size_t)(prm.len / (Py_ssize_t)sizeof(double)))) {
            PyErr_Format(PyExc_ValueError, "unit: lamp %zd has an invalid intensity table", k);
            goto done;
        }
    }
    const double *p = pts.buf, *n = has_n ? nrm.buf : NULL;
    double *e = out.buf;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t t = 0; t < n_t; t++)
        twin_warn_row(lamps, (size_t)n_l, p + 3 * t, n ? n + 3 * t : NULL, e + t * n_l);
    Py_END_ALLOW_THREADS
    ret = Py_NewRef(Py_None);
done:
    PyMem_Free(lamps);
    PyBuffer_Release(&pts);
    PyBuffer_Release(&prm);
    PyBuffer_Release(&out);
    if (has_n && nrm.obj) PyBuffer_Release(&nrm);
    return ret;
}

static PyMethodDef methods[] = {
    {"unit", warn_unit, METH_VARARGS,
     "unit(points, normals, params, out, T, L): out (T, L) float64 = illuminance [lx] per unit "
     "output at points (T, 3) with normals (T, 3) or None, lamps params (L, K) packed "
     "(LampPack.packed); C-contiguous float64 buffers, the GIL released."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "warn",
                                    "The Warn illuminance kernel (see warn_kernel.h).", -1,
                                    methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_warn(void)
{
    PyObject *m = PyModule_Create(&module);
    if (m && PyModule_AddIntConstant(m, "K", TWIN_WARN_K) < 0) Py_CLEAR(m);
    return m;
}
