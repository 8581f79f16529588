/* The Warn lamp model for one (target, lamp) pair, in one fused pass.
 *
 * The same quantity as twin.direct.unit_contributions for one pair: illuminance [lx]
 * per unit output of one lamp at one point,
 *
 *     E = I0 · cos_i · f(d) · cos^c γ · cone · flaps · doors
 *
 * with the semantics of twin/lamp.py and the numpy kernel of twin/direct.py (which stays
 * the reference path; twin/reference.py is the slow obvious oracle the tests compare with).
 * Pure C11 + <math.h>: no Python, no allocation, no global state, so any kernel (twin/_native/
 * warn.c, the renderer's shade.c) can include it and call it with the GIL released.
 *
 * I/O contract (stable; owner: the Warn kernel, twin/_native/warn.c; do not edit elsewhere)
 * ---------------------------------------------------------------------------------------
 *   Lamp parameters come from Python as a C-contiguous float64 array (L, TWIN_WARN_K):
 *   LampPack.packed, built by twin.direct.pack_lamps; column TWIN_WARN_COL_* below.
 *   Unpack each row once with twin_warn_unpack (returns 0 on a malformed row), then bind a
 *   table lamp's table with twin_warn_bind(lp, packed, n_doubles) (0 on a bad table): the
 *   packed buffer may hold rows past the L lamp rows, where the tables are (LampPack.packed).
 *
 *   double twin_warn_unit(const twin_warn_lamp *lp, const double p[3], const double *n)
 *       illuminance [lx] per unit output at point p [m] on a surface of unit normal n, or
 *       n == NULL for normal incidence (E⊥ = I f(d), the surface facing the lamp). ≥ 0 and
 *       finite for valid input (a target at the lamp is floored, see TWIN_WARN_D2_FLOOR).
 *   void twin_warn_row(const twin_warn_lamp *lamps, size_t n_lamps, const double p[3],
 *                      const double *n, double *out)
 *       twin_warn_unit for every lamp, out[k] for lamp k (n_lamps contiguous values).
 *   int twin_warn_front(const twin_warn_lamp *lp, const double p[3], const double *n,
 *                       twin_warn_geom *g)
 *   double twin_warn_tail(const twin_warn_lamp *lp, const twin_warn_geom *g, int has_n)
 *       the two stages of twin_warn_unit (= front ? tail : 0): front fills the pair's
 *       geometry and says whether the cheap culls (facing, behind, hard cone) keep it; tail
 *       is the costly rest. For loops that gather the kept pairs first (twin_warn_row).
 *   double twin_warn_to_lamp(const twin_warn_lamp *lp, const double p[3], double dir[3])
 *       unit direction dir from p toward the lamp and returns the distance [m], with the
 *       same floor rule (a point at the lamp looks back along the aim: dir = −aim, distance
 *       √TWIN_WARN_D2_FLOOR). For shadow rays and specular terms.
 *
 * Rules, as in twin/lamp.py + twin/direct.py (per lamp, by its flags):
 *   d = p − lamp (lamp → target); |d|² < TWIN_WARN_D2_FLOOR: d = aim·√FLOOR, d² = FLOOR.
 *   normals: lit only where N·(lamp − p) > 0, cos_i = min(−N·d/|d|, 1); n == NULL: cos_i = 1.
 *   c > 0 (TWIN_WARN_WARN): nothing where z = d·aim ≤ 0; cos^c γ = exp(c·log max(cos γ,
 *     1e-300)) with cos γ = min(z/|d|, 1); cos γ = 1 gives 1 for every c (c = inf included).
 *     A whole c in [1, TWIN_WARN_INT_C_MAX] (decided once, twin_warn_unpack: c_int) is
 *     cos^c γ by multiplication instead (twin_warn_ipow, as lamp.warn_factor), as accurate
 *     and cheaper than exp + log (2-4x, 1.7x at 1024); it underflows to 0 (never NaN) for
 *     tiny cos γ.
 *     c = 0: 1 everywhere (a bare bulb).
 *   cone δ < π (TWIN_WARN_CONE): lit where z ≥ |d| cos δ. Soft edge w > 0
 *     (TWIN_WARN_SOFT_CONE): 1 where cos γ ≥ cos max(δ − w, 0), else smoothstep((δ − γ)/w).
 *   flaps (TWIN_WARN_FLAPS, z limits only with TWIN_WARN_FLAPS_Z): x, y, z (lamp frame) in
 *     [min, max]; ±inf never cuts; soft w: smoothstep((v − min)/w)·smoothstep((max − v)/w)
 *     on the band within w of a limit (a range narrower than 2w never reaches 1; a zero-width
 *     range lights nothing).
 *   doors (TWIN_WARN_DOORS): atan2(x, z) ∈ [x_min, x_max], atan2(y, z) ∈ [y_min, y_max],
 *     same soft rule on the angle. TWIN_WARN_DOOR_TAN (every limit in (−π/2, π/2)): tested
 *     as z ≥ 0 and z·tan(lo) ≤ u ≤ z·tan(hi), atan2 only on soft bands.
 *   table (TWIN_WARN_TABLE): × twin_table_eval(table, x, y, z) (table_kernel.h) in place
 *     of cos^c γ (c is 0 for a table lamp); TWIN_WARN_FRONT: nothing where z ≤ 0.
 *   attenuation: physical f = 1/(d² + r²); Hearn–Baker (TWIN_WARN_HB)
 *     f = min(1, 1/(a0 + a1 d + a2 d²)), a zero denominator giving 1.
 */
#ifndef TWIN_NATIVE_WARN_KERNEL_H
#define TWIN_NATIVE_WARN_KERNEL_H

#include <math.h>
#include <stddef.h>
#include "table_kernel.h"

/* squared distance [m²] below which a target counts as at the lamp (illuminance.D2_FLOOR) */
#define TWIN_WARN_D2_FLOOR 1e-24
#define TWIN_WARN_D_FLOOR 1e-12
/* smallest cosine inside log() (lamp.TINY_COS) */
#define TWIN_WARN_TINY_COS 1e-300
/* largest whole Warn exponent c evaluated by multiplication (lamp.INT_C_MAX): up to it the
 * ≤ 10 squarings + ≤ 10 products err less than exp(c·log cos γ) does (whose relative error
 * is ~|c log cos γ|·2^−53, up to ~745 ulp), and cost less */
#define TWIN_WARN_INT_C_MAX 1024

/* columns of one packed lamp row (LampPack.packed[k]) */
enum {
    TWIN_WARN_COL_POS = 0,        /* 3: position [m] */
    TWIN_WARN_COL_FX = 3,         /* 3: lamp +x in world coordinates */
    TWIN_WARN_COL_FY = 6,         /* 3: lamp +y */
    TWIN_WARN_COL_FZ = 9,         /* 3: lamp +z = aim */
    TWIN_WARN_COL_I0 = 12,        /* I0 [cd] at full output */
    TWIN_WARN_COL_C = 13,         /* Warn exponent c [1] */
    TWIN_WARN_COL_CONE_COS = 14,  /* cos δ */
    TWIN_WARN_COL_CONE = 15,      /* δ [rad] */
    TWIN_WARN_COL_CONE_SOFT = 16, /* w [rad] */
    TWIN_WARN_COL_CONE_IN = 17,   /* cos max(δ − w, 0) */
    TWIN_WARN_COL_FLAPS = 18,     /* 6: x_min, x_max, y_min, y_max, z_min, z_max [m] */
    TWIN_WARN_COL_FLAP_SOFT = 24, /* [m] */
    TWIN_WARN_COL_DOORS = 25,     /* 4: x_min, x_max, y_min, y_max [rad] */
    TWIN_WARN_COL_DOOR_SOFT = 29, /* [rad] */
    TWIN_WARN_COL_DOOR_TAN = 30,  /* 8: lamp.door_tangents (0 without the tangent path) */
    TWIN_WARN_COL_ATTEN = 38,     /* 3: a0 [1], a1 [1/m], a2 [1/m²] (Hearn–Baker) */
    TWIN_WARN_COL_R2 = 41,        /* emitting-disc radius² [m²] */
    TWIN_WARN_COL_FLAGS = 42,     /* feature bits below, as an exact integer */
    TWIN_WARN_COL_TABLE = 43,     /* offset [doubles] of the lamp's table in the packed buffer */
    TWIN_WARN_K = 44
};

/* feature bits: a feature a lamp does not have costs it nothing */
enum {
    TWIN_WARN_WARN = 1,       /* c > 0 */
    TWIN_WARN_CONE = 2,       /* δ < π: cull outside the cone */
    TWIN_WARN_SOFT_CONE = 4,  /* w > 0: smooth cone edge */
    TWIN_WARN_FLAPS = 8,      /* some finite flap limit */
    TWIN_WARN_FLAPS_Z = 16,   /* a finite z flap limit */
    TWIN_WARN_SOFT_FLAPS = 32,
    TWIN_WARN_DOORS = 64,     /* some door limit inside (−π, π) */
    TWIN_WARN_DOOR_TAN = 128, /* every door limit inside (−π/2, π/2) */
    TWIN_WARN_SOFT_DOORS = 256,
    TWIN_WARN_HB = 512,       /* Hearn–Baker attenuation (else physical) */
    TWIN_WARN_TABLE = 1024,   /* a measured table (table_kernel.h) instead of cos^c */
    TWIN_WARN_FRONT = 2048,   /* nothing emitted behind the lamp (z <= 0): cull there */
    TWIN_WARN_ALL_FLAGS = 4095
};

typedef struct {
    double pos[3], fx[3], fy[3], fz[3];
    double i0, c;
    unsigned c_int; /* c if a whole number in [1, TWIN_WARN_INT_C_MAX], else 0 */
    double cone_cos, cone, cone_soft, cone_in;
    double flaps[6], flap_soft;
    double doors[4], door_soft, door_tan[8];
    double atten[3], r2;
    unsigned flags;
    double table_at;     /* TWIN_WARN_COL_TABLE */
    const double *table; /* the table (twin_warn_bind), NULL until bound */
} twin_warn_lamp;

/* one packed row (TWIN_WARN_K doubles) into *lp; 0 if its flags are not valid bits */
static inline int twin_warn_unpack(const double *row, twin_warn_lamp *lp)
{
    for (int k = 0; k < 3; k++) {
        lp->pos[k] = row[TWIN_WARN_COL_POS + k];
        lp->fx[k] = row[TWIN_WARN_COL_FX + k];
        lp->fy[k] = row[TWIN_WARN_COL_FY + k];
        lp->fz[k] = row[TWIN_WARN_COL_FZ + k];
        lp->atten[k] = row[TWIN_WARN_COL_ATTEN + k];
    }
    lp->i0 = row[TWIN_WARN_COL_I0];
    lp->c = row[TWIN_WARN_COL_C];
    lp->c_int = lp->c >= 1.0 && lp->c <= TWIN_WARN_INT_C_MAX && lp->c == floor(lp->c)
                    ? (unsigned)lp->c : 0u;
    lp->cone_cos = row[TWIN_WARN_COL_CONE_COS];
    lp->cone = row[TWIN_WARN_COL_CONE];
    lp->cone_soft = row[TWIN_WARN_COL_CONE_SOFT];
    lp->cone_in = row[TWIN_WARN_COL_CONE_IN];
    for (int k = 0; k < 6; k++) lp->flaps[k] = row[TWIN_WARN_COL_FLAPS + k];
    lp->flap_soft = row[TWIN_WARN_COL_FLAP_SOFT];
    for (int k = 0; k < 4; k++) lp->doors[k] = row[TWIN_WARN_COL_DOORS + k];
    lp->door_soft = row[TWIN_WARN_COL_DOOR_SOFT];
    for (int k = 0; k < 8; k++) lp->door_tan[k] = row[TWIN_WARN_COL_DOOR_TAN + k];
    lp->r2 = row[TWIN_WARN_COL_R2];
    lp->table_at = row[TWIN_WARN_COL_TABLE];
    lp->table = NULL;
    double f = row[TWIN_WARN_COL_FLAGS];
    if (!(f >= 0.0 && f <= (double)TWIN_WARN_ALL_FLAGS) || f != floor(f)) {
        lp->flags = 0;
        return 0;
    }
    lp->flags = (unsigned)f;
    return 1;
}

/* point a table lamp at its table in the packed buffer base (n doubles in all); 0 if its
 * offset or table is not valid (a lamp without a table: 1, nothing to do) */
static inline int twin_warn_bind(twin_warn_lamp *lp, const double *base, size_t n)
{
    if (!(lp->flags & TWIN_WARN_TABLE)) return 1;
    const double at = lp->table_at;
    if (!(at >= 0.0 && at < (double)n) || at != floor(at)) return 0;
    if (!twin_table_size(base + (size_t)at, n - (size_t)at)) return 0;
    lp->table = base + (size_t)at;
    return 1;
}

/* b^n for a whole n ≥ 1 by binary powering (right to left: r = b^(bits of n so far));
 * the same products in the same order as lamp.whole_power, so the two agree to the bit.
 * For b in (0, 1] every product is in [0, 1]: an underflow gives 0, never NaN or inf. */
static inline double twin_warn_ipow(double b, unsigned n)
{
    double r = (n & 1u) ? b : 1.0;
    while (n >>= 1) {
        b *= b;
        if (n & 1u) r *= b;
    }
    return r;
}

/* 3t² − 2t³ of t clipped to [0, 1] */
static inline double twin_warn_smoothstep(double t)
{
    t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
    return t * t * (3.0 - 2.0 * t);
}

/* the soft window on the band of a soft edge (w > 0), an infinite limit counting as 1 */
static inline double twin_warn_window(double v, double lo, double hi, double w)
{
    double a = isfinite(lo) ? twin_warn_smoothstep((v - lo) / w) : 1.0;
    double b = isfinite(hi) ? twin_warn_smoothstep((hi - v) / w) : 1.0;
    return a * b;
}

/* lamp.inside: 1 in [lo, hi], 0 outside, a smooth band of width w (≥ 0) inside each limit */
static inline double twin_warn_inside(double v, double lo, double hi, double w)
{
    if (!(v >= lo && v <= hi)) return 0.0;
    if (!(w > 0.0) || (v >= lo + w && v <= hi - w)) return 1.0;
    return twin_warn_window(v, lo, hi, w);
}

/* one door axis on the tangent path: u lamp-frame x or y, z ≥ 0 already checked */
static inline double twin_warn_door_tan(double u, double z, double lo, double hi, double w,
                                        double t_lo, double t_hi, double t_lo_in,
                                        double t_hi_in)
{
    if (!(u >= z * t_lo && u <= z * t_hi)) return 0.0;
    if (!(w > 0.0)) return 1.0;
    if (u >= z * t_lo_in && u <= z * t_hi_in && !(t_lo_in >= t_hi_in)) return 1.0;
    return twin_warn_window(atan2(u, z), lo, hi, w);
}

/* the pair's geometry, from twin_warn_front: lamp → target d (floored), |d|², |d|, z = d·aim,
 * N·d (0 without a normal) */
typedef struct {
    double dx, dy, dz, d2, d, z, facing;
} twin_warn_geom;

/* The cheap first stage of twin_warn_unit: the geometry, and 0 if the pair is culled
 * (surface facing away, behind a lamp with c > 0, outside a hard cone), else 1. The culling
 * tests are combined without branches so a loop over lamps does not mispredict them. */
static inline int twin_warn_front(const twin_warn_lamp *lp, const double p[3],
                                  const double *n, twin_warn_geom *g)
{
    const unsigned fl = lp->flags;
    double dx = p[0] - lp->pos[0], dy = p[1] - lp->pos[1], dz = p[2] - lp->pos[2];
    double d2 = dx * dx + dy * dy + dz * dz;
    if (d2 < TWIN_WARN_D2_FLOOR) { /* coincident with the lamp: look along its aim */
        dx = lp->fz[0] * TWIN_WARN_D_FLOOR;
        dy = lp->fz[1] * TWIN_WARN_D_FLOOR;
        dz = lp->fz[2] * TWIN_WARN_D_FLOOR;
        d2 = TWIN_WARN_D2_FLOOR;
    }
    const double z = dx * lp->fz[0] + dy * lp->fz[1] + dz * lp->fz[2]; /* along the aim [m] */
    const double d = sqrt(d2);
    /* the surface faces the lamp: N·(lamp − p) > 0 */
    const double facing = n ? n[0] * dx + n[1] * dy + n[2] * dz : 0.0;
    g->dx = dx;
    g->dy = dy;
    g->dz = dz;
    g->d2 = d2;
    g->d = d;
    g->z = z;
    g->facing = facing;
    return ((n == NULL) | (facing < 0.0))
           & (!(fl & (TWIN_WARN_WARN | TWIN_WARN_FRONT)) | (z > 0.0)) /* nothing behind */
           & (!(fl & TWIN_WARN_CONE) | (z >= d * lp->cone_cos));
}

/* The costly second stage for a pair twin_warn_front kept: illuminance [lx] per unit
 * output; has_n whether the pair has a normal (n != NULL in twin_warn_front). */
/* the arguments of the two atan2 of a table lamp's pair (twin_table_eval): for the unit
 * direction (x, y, z), Type C u = atan2(y, x), v = atan2(√(x² + y²), z); B u = atan2(x,
 * √(y² + z²)), v = atan2(y, z); A u = atan2(x, z), v = atan2(y, √(x² + z²)) */
static inline void twin_table_inputs(const twin_warn_lamp *lp, const twin_warn_geom *g,
                                     double *a, double *b, double *c, double *d)
{
    const double inv_d = 1.0 / g->d;
    const double x = (g->dx * lp->fx[0] + g->dy * lp->fx[1] + g->dz * lp->fx[2]) * inv_d;
    const double y = (g->dx * lp->fy[0] + g->dy * lp->fy[1] + g->dz * lp->fy[2]) * inv_d;
    const double z = g->z * inv_d;
    const double kind = lp->table ? lp->table[0] : 1.0;
    if (kind == 1.0) {
        *a = y, *b = x, *c = sqrt(x * x + y * y), *d = z;
    } else if (kind == 2.0) {
        *a = x, *b = sqrt(y * y + z * z), *c = y, *d = z;
    } else {
        *a = x, *b = z, *c = y, *d = sqrt(x * x + z * z);
    }
}

static inline double twin_warn_tail_t(const twin_warn_lamp *lp, const twin_warn_geom *g,
                                      int has_n, int with_table)
{
    const unsigned fl = lp->flags;
    const double dx = g->dx, dy = g->dy, dz = g->dz, d2 = g->d2, d = g->d, z = g->z;
    const double facing = g->facing;
    const double inv_d = 1.0 / d;
    double val = lp->i0;
    if (has_n) {
        const double cos_i = -facing * inv_d;
        val *= cos_i > 1.0 ? 1.0 : cos_i;
    }
    if (fl & TWIN_WARN_HB) {
        double q = 1.0 / (lp->atten[0] + lp->atten[1] * d + lp->atten[2] * d2);
        val *= q > 1.0 ? 1.0 : q;
    } else {
        val /= d2 + lp->r2;
    }
    double cg = z * inv_d;
    cg = cg > 1.0 ? 1.0 : (cg < -1.0 ? -1.0 : cg);
    if ((fl & TWIN_WARN_WARN) && cg < 1.0) {
        if (!(cg > 0.0)) return 0.0;
        val *= lp->c_int ? twin_warn_ipow(cg, lp->c_int)
                         : exp(lp->c * log(cg > TWIN_WARN_TINY_COS ? cg : TWIN_WARN_TINY_COS));
    }
    if (fl & TWIN_WARN_SOFT_CONE) {
        if (!(cg >= lp->cone_cos)) return 0.0;
        if (!(cg >= lp->cone_in))
            val *= twin_warn_smoothstep((lp->cone - acos(cg)) / lp->cone_soft);
    }
    if (!(fl & (TWIN_WARN_FLAPS | TWIN_WARN_DOORS | TWIN_WARN_TABLE)) || val == 0.0) return val;
    const double x = dx * lp->fx[0] + dy * lp->fx[1] + dz * lp->fx[2];
    const double y = dx * lp->fy[0] + dy * lp->fy[1] + dz * lp->fy[2];
    if ((fl & TWIN_WARN_TABLE) && with_table) {
        val *= lp->table ? twin_table_eval(lp->table, x * inv_d, y * inv_d, z * inv_d) : 0.0;
        if (val == 0.0) return 0.0;
    }
    if (fl & TWIN_WARN_FLAPS) {
        const double *f = lp->flaps, w = lp->flap_soft;
        val *= twin_warn_inside(x, f[0], f[1], w);
        if (val == 0.0) return 0.0;
        val *= twin_warn_inside(y, f[2], f[3], w);
        if ((fl & TWIN_WARN_FLAPS_Z) && val != 0.0) val *= twin_warn_inside(z, f[4], f[5], w);
        if (val == 0.0) return 0.0;
    }
    if (fl & TWIN_WARN_DOORS) {
        const double *g = lp->doors, w = lp->door_soft;
        if (fl & TWIN_WARN_DOOR_TAN) {
            const double *t = lp->door_tan;
            if (!(z >= 0.0)) return 0.0;
            val *= twin_warn_door_tan(x, z, g[0], g[1], w, t[0], t[1], t[4], t[5]);
            if (val == 0.0) return 0.0;
            val *= twin_warn_door_tan(y, z, g[2], g[3], w, t[2], t[3], t[6], t[7]);
        } else {
            val *= twin_warn_inside(atan2(x, z), g[0], g[1], w);
            if (val == 0.0) return 0.0;
            val *= twin_warn_inside(atan2(y, z), g[2], g[3], w);
        }
    }
    return val;
}

static inline double twin_warn_tail(const twin_warn_lamp *lp, const twin_warn_geom *g,
                                    int has_n)
{
    return twin_warn_tail_t(lp, g, has_n, 1);
}

static inline double twin_warn_unit(const twin_warn_lamp *lp, const double p[3],
                                    const double *n)
{
    twin_warn_geom g;
    return twin_warn_front(lp, p, n, &g) ? twin_warn_tail(lp, &g, n != NULL) : 0.0;
}

/* all lamps at one point: the cheap stage over every lamp, then the costly one over the
 * pairs kept (gathered without branches, blocks of 64 lamps on the stack) */
static inline void twin_warn_row(const twin_warn_lamp *lamps, size_t n_lamps,
                                 const double p[3], const double *n, double *out)
{
    enum { BLOCK = 64 };
    twin_warn_geom g[BLOCK];
    unsigned idx[BLOCK], tix[BLOCK];
    double ta[BLOCK], tb[BLOCK], tc[BLOCK], td[BLOCK];
    for (size_t s = 0; s < n_lamps; s += BLOCK) {
        const size_t m = n_lamps - s < BLOCK ? n_lamps - s : BLOCK;
        unsigned kept = 0, nt = 0;
        for (size_t k = 0; k < m; k++) {
            idx[kept] = (unsigned)k;
            kept += (unsigned)twin_warn_front(&lamps[s + k], p, n, &g[kept]);
            out[s + k] = 0.0;
        }
        for (unsigned j = 0; j < kept; j++) {
            const twin_warn_lamp *lp = &lamps[s + idx[j]];
            const int tab = (lp->flags & TWIN_WARN_TABLE) != 0;
            const double v = twin_warn_tail_t(lp, &g[j], n != NULL, !tab);
            out[s + idx[j]] = v;
            if (tab && v != 0.0) { /* the table factor of these pairs: in one batch below */
                twin_table_inputs(lp, &g[j], &ta[nt], &tb[nt], &tc[nt], &td[nt]);
                tix[nt++] = idx[j];
            }
        }
        if (!nt) continue;
        /* the costly angles of the whole batch in branch-free loops (they vectorise); a
         * rotational table's C is not needed: those pairs are left out of the first */
        unsigned nu = 0, ui[BLOCK];
        for (unsigned k = 0; k < nt; k++) {
            const double *t = lamps[s + tix[k]].table;
            ui[nu] = k;
            nu += !(t && t[0] == 1.0 && t[11] == 1.0);
        }
        double ua[BLOCK], ub[BLOCK];
        for (unsigned k = 0; k < nu; k++) {
            ua[k] = ta[ui[k]];
            ub[k] = tb[ui[k]];
        }
        for (unsigned k = 0; k < nu; k++) ua[k] = twin_table_atan2(ua[k], ub[k]);
        for (unsigned k = 0; k < nt; k++) ta[k] = 0.0;
        for (unsigned k = 0; k < nu; k++) ta[ui[k]] = ua[k];
        for (unsigned k = 0; k < nt; k++) tc[k] = twin_table_atan2(tc[k], td[k]);
        for (unsigned k = 0; k < nt; k++) {
            const twin_warn_lamp *lp = &lamps[s + tix[k]];
            out[s + tix[k]] *= lp->table ? twin_table_at(lp->table, ta[k], tc[k]) : 0.0;
        }
    }
}

static inline double twin_warn_to_lamp(const twin_warn_lamp *lp, const double p[3],
                                       double dir[3])
{
    double dx = lp->pos[0] - p[0], dy = lp->pos[1] - p[1], dz = lp->pos[2] - p[2];
    double d2 = dx * dx + dy * dy + dz * dz;
    if (d2 < TWIN_WARN_D2_FLOOR) {
        dir[0] = -lp->fz[0];
        dir[1] = -lp->fz[1];
        dir[2] = -lp->fz[2];
        return TWIN_WARN_D_FLOOR;
    }
    double d = sqrt(d2), inv = 1.0 / d;
    dir[0] = dx * inv;
    dir[1] = dy * inv;
    dir[2] = dz * inv;
    return d;
}

#endif
