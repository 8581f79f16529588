/* A measured intensity table in the lamp frame: bilinear I / I_peak toward a direction.
 *
 * The C twin of twin.photometry.table.relative_intensity (the numpy reference; the same
 * tests run on both). A table is a flat float64 block (twin.photometry.table.pack_table):
 *   header (TWIN_TABLE_HEADER): kind (1 C, 2 B, 3 A), nu, nv, nlu, nlv, u_lo, u_hi, v_lo,
 *     v_hi, lookup scale u, lookup scale v, 1 if every u row is the same (rotational) else 0
 *   u (nu) [rad], v (nv) [rad], lookup u (nlu + 1), lookup v (nlv + 1) cell indices,
 *   rel (nu × nv, v fastest) [1], 1 / (cell width) of u (nu − 1) and of v (nv − 1) [1/rad]
 * Angles of a lamp-frame direction (x, y, z): C: u = atan2(y, x) in [0, 2π), v = γ =
 * atan2(hypot(x, y), z); B: u = H = atan2(x, hypot(y, z)), v = V = atan2(y, z); A: u = H =
 * atan2(x, z), v = V = atan2(y, hypot(x, z)). Outside [u_lo, u_hi] × [v_lo, v_hi]: 0.
 * The lookup tables give, for an angle in equal lookup cell k, the first grid cell that can
 * hold it; the search then steps forward (at most a step or two: twin/photometry/table.py
 * makes the lookup cells no wider than half the smallest angle step).
 */
#ifndef TWIN_TABLE_KERNEL_H
#define TWIN_TABLE_KERNEL_H

#include <math.h>
#include <stddef.h>

enum { TWIN_TABLE_HEADER = 12 };

/* the number of doubles of a table block whose header is at t (0 if the header is not valid) */
static inline size_t twin_table_size(const double *t, size_t avail)
{
    if (avail < TWIN_TABLE_HEADER) return 0;
    const double kind = t[0], nu = t[1], nv = t[2], nlu = t[3], nlv = t[4];
    if (!(kind == 1.0 || kind == 2.0 || kind == 3.0)) return 0;
    if (!(nu >= 2 && nv >= 2 && nlu >= 1 && nlv >= 1 && nu < 1e6 && nv < 1e6 && nlu < 1e6 &&
          nlv < 1e6))
        return 0;
    size_t n = TWIN_TABLE_HEADER + (size_t)nu + (size_t)nv + (size_t)nlu + 1 + (size_t)nlv + 1 +
               (size_t)nu * (size_t)nv + (size_t)nu - 1 + (size_t)nv - 1;
    if (n > avail) return 0;
    /* every lookup entry names a cell of its grid */
    const double *lu = t + TWIN_TABLE_HEADER + (size_t)nu + (size_t)nv;
    for (size_t k = 0; k <= (size_t)nlu + (size_t)nlv + 1; k++) {
        const double lim = (k <= (size_t)nlu ? nu : nv) - 2;
        if (!(lu[k] >= 0 && lu[k] <= lim)) return 0;
    }
    return n;
}

/* atan(t) for t in [0, 1]: t · g(t²) with g a degree-14 polynomial fitted to atan(t)/t
 * (Chebyshev least squares, converted to powers of t²; max error 4e-13 rad on [0, 1]
 * against numpy.arctan; the kernel is compared with the numpy reference path at 1e-9 in
 * tests/photometry/test_kernel.py). One Horner chain, no division, no branch. */
static const double TWIN_TABLE_ATAN_C[15] = {
    9.99999999997504108e-01,
    -3.33333332907135460e-01,
    1.99999978373349097e-01,
    -1.42856627580259354e-01,
    1.11104094715860607e-01,
    -9.08482417955179672e-02,
    7.65635222729695586e-02,
    -6.51518986986992371e-02,
    5.41230865995459137e-02,
    -4.16095945782574417e-02,
    2.76221392766951082e-02,
    -1.46309166799879781e-02,
    5.63441104188739696e-03,
    -1.37697424722184976e-03,
    1.58517607118044369e-04};

static inline double twin_table_atan01(double t)
{
    const double z = t * t;
    double g = TWIN_TABLE_ATAN_C[14];
    for (int k = 13; k >= 0; k--) g = g * z + TWIN_TABLE_ATAN_C[k];
    return t * g;
}

/* atan2(y, x) with libm's signs and quadrants (atan2(±0, −0) = ±π), |error| ≤ 4e-13 rad,
 * at a fraction of libm's cost (one division) */
static inline double twin_table_atan2(double y, double x)
{
    const double ax = fabs(x), ay = fabs(y);
    const int steep = ay > ax;
    const double n = steep ? ax : ay, d = steep ? ay : ax;
    double a = d > 0.0 ? twin_table_atan01(isinf(d) ? 0.0 : n / d) : 0.0;
    a = steep ? M_PI_2 - a : a;
    a = signbit(x) ? M_PI - a : a;
    return copysign(a, y);
}

/* the cell i of grid g (n points) holding a, and the fraction of a in it, clipped to [0, 1] */
static inline size_t twin_table_cell(const double *g, size_t n, const double *lut, size_t nl,
                                     double lo, double scale, const double *inv_w, double a,
                                     double *frac)
{
    double kf = (a - lo) * scale;
    size_t k = kf <= 0.0 ? 0 : (kf >= (double)nl ? nl : (size_t)kf);
    size_t i = (size_t)lut[k];
    /* a lookup cell spans at most two grid cells (table.py: LUT_PER_STEP = 2), so one
     * branch-free step finds the cell; the loop is for grids past the lookup table's cap */
    i += (i + 2 < n) & (a > g[i + 1]);
    while (i + 2 < n && a > g[i + 1]) i++;
    double f = (a - g[i]) * inv_w[i];
    *frac = f < 0.0 ? 0.0 : (f > 1.0 ? 1.0 : f);
    return i;
}

/* I / I_peak [1] of table t at its angles: atan2 results au = u, av = v as twin_table_eval
 * computes them (the C wrap of u to [0, 2π) and the rotational shortcut done here) */
static inline double twin_table_at(const double *t, double u, double v)
{
    const size_t nu = (size_t)t[1], nv = (size_t)t[2], nlu = (size_t)t[3], nlv = (size_t)t[4];
    if (t[0] == 1.0) u = t[11] == 1.0 ? t[5] : (u < 0.0 ? u + 2.0 * M_PI : u);
    if (!(u >= t[5] && u <= t[6] && v >= t[7] && v <= t[8])) return 0.0;
    const double *gu = t + TWIN_TABLE_HEADER, *gv = gu + nu, *lu = gv + nv, *lv = lu + nlu + 1;
    const double *rel = lv + nlv + 1, *iu = rel + nu * nv, *iv = iu + nu - 1;
    double s, r;
    const size_t i = twin_table_cell(gu, nu, lu, nlu, t[5], t[9], iu, u, &s);
    const size_t j = twin_table_cell(gv, nv, lv, nlv, t[7], t[10], iv, v, &r);
    const double *a = rel + i * nv + j, *b = a + nv;
    return (1.0 - s) * ((1.0 - r) * a[0] + r * a[1]) + s * ((1.0 - r) * b[0] + r * b[1]);
}

/* I / I_peak [1] of table t toward the lamp-frame unit direction (x, y, z) */
static inline double twin_table_eval(const double *t, double x, double y, double z)
{
    double u, v;
    if (t[0] == 1.0) {
        u = t[11] == 1.0 ? 0.0 : twin_table_atan2(y, x); /* rotational: C does not matter */
        v = twin_table_atan2(sqrt(x * x + y * y), z);
    } else if (t[0] == 2.0) {
        u = twin_table_atan2(x, sqrt(y * y + z * z));
        v = twin_table_atan2(y, z);
    } else {
        u = twin_table_atan2(x, z);
        v = twin_table_atan2(y, sqrt(x * x + z * z));
    }
    return twin_table_at(t, u, v);
}

#endif
