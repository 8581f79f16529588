/* A measured intensity table in the lamp frame: bilinear I / I_peak toward a direction.
 *
 * The C twin of twin.photometry.table.relative_intensity (the numpy reference; the same
 * tests run on both). A table is a flat float64 block (twin.photometry.table.pack_table):
 *   header (TWIN_TABLE_HEADER): kind (1 C, 2 B, 3 A), nu, nv, nlu, nlv, u_lo, u_hi, v_lo,
 *     v_hi, lookup scale u, lookup scale v, 0
 *   u (nu) [rad], v (nv) [rad], lookup u (nlu + 1), lookup v (nlv + 1) cell indices,
 *   rel (nu × nv, v fastest) [1]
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
               (size_t)nu * (size_t)nv;
    if (n > avail) return 0;
    /* every lookup entry names a cell of its grid */
    const double *lu = t + TWIN_TABLE_HEADER + (size_t)nu + (size_t)nv;
    for (size_t k = 0; k <= (size_t)nlu + (size_t)nlv + 1; k++) {
        const double lim = (k <= (size_t)nlu ? nu : nv) - 2;
        if (!(lu[k] >= 0 && lu[k] <= lim)) return 0;
    }
    return n;
}

/* the cell i of grid g (n points) holding a, and the fraction of a in it, clipped to [0, 1] */
static inline size_t twin_table_cell(const double *g, size_t n, const double *lut, size_t nl,
                                     double lo, double scale, double a, double *frac)
{
    double kf = (a - lo) * scale;
    size_t k = kf <= 0.0 ? 0 : (kf >= (double)nl ? nl : (size_t)kf);
    size_t i = (size_t)lut[k];
    while (i + 2 < n && a > g[i + 1]) i++;
    const double w = g[i + 1] - g[i];
    double f = w > 0.0 ? (a - g[i]) / w : 0.0;
    *frac = f < 0.0 ? 0.0 : (f > 1.0 ? 1.0 : f);
    return i;
}

/* I / I_peak [1] of table t toward the lamp-frame direction (x, y, z), not all 0 */
static inline double twin_table_eval(const double *t, double x, double y, double z)
{
    const size_t nu = (size_t)t[1], nv = (size_t)t[2], nlu = (size_t)t[3], nlv = (size_t)t[4];
    double u, v;
    if (t[0] == 1.0) {
        u = atan2(y, x);
        if (u < 0.0) u += 2.0 * M_PI;
        v = atan2(sqrt(x * x + y * y), z);
    } else if (t[0] == 2.0) {
        u = atan2(x, sqrt(y * y + z * z));
        v = atan2(y, z);
    } else {
        u = atan2(x, z);
        v = atan2(y, sqrt(x * x + z * z));
    }
    if (!(u >= t[5] && u <= t[6] && v >= t[7] && v <= t[8])) return 0.0;
    const double *gu = t + TWIN_TABLE_HEADER, *gv = gu + nu, *lu = gv + nv, *lv = lu + nlu + 1;
    const double *rel = lv + nlv + 1;
    double s, r;
    const size_t i = twin_table_cell(gu, nu, lu, nlu, t[5], t[9], u, &s);
    const size_t j = twin_table_cell(gv, nv, lv, nlv, t[7], t[10], v, &r);
    const double *a = rel + i * nv + j, *b = a + nv;
    return (1.0 - s) * ((1.0 - r) * a[0] + r * a[1]) + s * ((1.0 - r) * b[0] + r * b[1]);
}

#endif
