#include "lampnode/motion.h"

#include <stddef.h>

uint64_t ln_isqrt64(uint64_t x)
{
    uint64_t res = 0;
    uint64_t bit = 1ULL << 62;
    while (bit > x) {
        bit >>= 2;
    }
    while (bit != 0u) {
        if (x >= res + bit) {
            x -= res + bit;
            res = (res >> 1) + bit;
        } else {
            res >>= 1;
        }
        bit >>= 2;
    }
    return res;
}

void ln_motor_init(ln_motor_t *m, int32_t pos)
{
    m->pos_u = (int64_t)pos * LN_USTEPS_PER_STEP;
    m->vel_m = 0;
    m->target = pos;
    m->offset = 0;
    m->measured = pos;
    m->home_goal = pos;
    m->lag_ms = 0;
    m->half = 0;
    m->state = LN_MOTOR_IDLE;
    m->homed = 0;
}

static int64_t div_round(int64_t a, int64_t b)
{
    /* b > 0; rounds half away from zero */
    return a >= 0 ? (a + b / 2) / b : -((-a + b / 2) / b);
}

int32_t ln_motor_cmd_steps(const ln_motor_t *m)
{
    return (int32_t)div_round(m->pos_u, LN_USTEPS_PER_STEP);
}

bool ln_motor_busy(const ln_motor_t *m)
{
    if (m->state == LN_MOTOR_STALLED) {
        return false;
    }
    return m->state == LN_MOTOR_HOMING || m->vel_m != 0 ||
           m->pos_u != (int64_t)m->target * LN_USTEPS_PER_STEP;
}

void ln_motion_step(ln_motor_t *m, int64_t goal_u, uint32_t vmax, uint32_t accel)
{
    int64_t r = goal_u - m->pos_u;
    int64_t v = m->vel_m;
    if (r == 0 && v == 0) {
        return;
    }
    /* Work in the direction of the goal: s = +1 / -1. With no distance
     * left but speed on, the motor is "moving away" and must turn round. */
    int64_t s = r > 0 ? 1 : (r < 0 ? -1 : (v > 0 ? -1 : 1));
    int64_t dist = r * s;        /* >= 0, micro-steps */
    int64_t vr = v * s;          /* speed towards goal, may be negative */
    int64_t a = (int64_t)accel;  /* milli-steps/s per tick */
    int64_t vmax_m = (int64_t)vmax * 1000;

    /* The position advances by the mean of the old and new velocity
     * (trapezoidal integration), so a ramp from 0 to k*a covers exactly
     * a*k^2/2 and braking from vn covers vn^2/(2a). The fastest vn that
     * can still stop at the goal satisfies (vr + vn)/2 + vn^2/(2a) <= dist:
     * vn <= (sqrt(a^2 + 8 a (dist - vr/2)) - a) / 2. */
    int64_t r_eff = dist - vr / 2;
    int64_t v_stop = 0;
    if (r_eff > 0) {
        /* So far away that a^2 + 8 a r would overflow 64 bits: no braking needed yet
         * (the stopping distance from top speed is at most ~2.2e15/a micro-steps). */
        if ((uint64_t)r_eff > (UINT64_MAX - (uint64_t)(a * a)) / (8u * (uint64_t)a)) {
            v_stop = INT64_MAX;
        } else {
            uint64_t disc = (uint64_t)(a * a) + 8u * (uint64_t)a * (uint64_t)r_eff;
            v_stop = ((int64_t)ln_isqrt64(disc) - a) / 2;
        }
    }

    int64_t vn;
    if (vr > vmax_m) {
        vn = vr - a > vmax_m ? vr - a : vmax_m; /* speed limit lowered: brake */
    } else {
        vn = vr + a < vmax_m ? vr + a : vmax_m;
    }
    if (vn > v_stop) {
        vn = v_stop;
    }
    int64_t step = (vr + vn) / 2;
    if (step >= dist && vr + vn > 0) {
        /* Arrives this tick; the residual speed is at most about one
         * tick's worth of deceleration. */
        m->pos_u = goal_u;
        m->vel_m = 0;
        m->half = 0;
        return;
    }
    /* Carry the odd half micro-step so slow moves lose nothing. */
    int64_t twice = (vr + vn) * s + m->half;
    int64_t moved = twice / 2;
    m->half = (int8_t)(twice - 2 * moved);
    m->pos_u += moved;
    m->vel_m = (int32_t)(vn * s);
}

int32_t ln_motor_stop_point(const ln_motor_t *m, uint32_t accel)
{
    int64_t v = m->vel_m;
    if (v == 0 || accel == 0u) {
        return ln_motor_cmd_steps(m);
    }
    int64_t d_u = (v * v) / (2 * (int64_t)accel); /* v^2 / 2a, micro-steps */
    int64_t stop_u = v > 0 ? m->pos_u + d_u : m->pos_u - d_u;
    /* Round away from the current position so no hard braking is needed. */
    int64_t q = stop_u / LN_USTEPS_PER_STEP;
    int64_t rem = stop_u % LN_USTEPS_PER_STEP;
    if (rem != 0) {
        if (v > 0 && rem > 0) {
            q += 1;
        } else if (v < 0 && rem < 0) {
            q -= 1;
        }
    }
    return (int32_t)q;
}

int32_t ln_stall_allowance(uint32_t vmax)
{
    return LN_STALL_FOLLOW_STEPS + (int32_t)(2u * (vmax / 1000u + 1u));
}

bool ln_motor_check_stall(ln_motor_t *m, int32_t measured, int32_t allowed)
{
    m->measured = measured;
    if (m->state == LN_MOTOR_STALLED) {
        return false;
    }
    int32_t err = ln_motor_cmd_steps(m) - measured;
    if (err < 0) {
        err = -err;
    }
    if (err <= allowed) {
        m->lag_ms = 0;
        return false;
    }
    if (m->lag_ms < LN_STALL_MS) {
        m->lag_ms++;
    }
    if (m->lag_ms < LN_STALL_MS) {
        return false;
    }
    /* Stalled: stop where the motor really is. */
    m->state = LN_MOTOR_STALLED;
    m->vel_m = 0;
    m->pos_u = (int64_t)measured * LN_USTEPS_PER_STEP;
    m->lag_ms = 0;
    return true;
}

int32_t ln_clamp_limits(int32_t x, int32_t lo, int32_t hi, bool *clamped)
{
    if (lo > hi) {
        int32_t t = lo;
        lo = hi;
        hi = t;
    }
    int32_t y = x < lo ? lo : (x > hi ? hi : x);
    if (clamped != NULL && y != x) {
        *clamped = true;
    }
    return y;
}
