/* Trapezoidal profile against hand-computed times and speeds. */
#include "lampnode/motion.h"
#include "test_util.h"

typedef struct run {
    uint32_t ticks;
    int32_t peak_vel_m; /* |velocity|, milli-steps/s */
    int overshoot;      /* went past the target */
} run_t;

static run_t move(int32_t from, int32_t to, uint32_t vmax, uint32_t accel)
{
    ln_motor_t m;
    ln_motor_init(&m, from);
    run_t r = {0, 0, 0};
    int64_t goal = (int64_t)to * LN_USTEPS_PER_STEP;
    while ((m.pos_u != goal || m.vel_m != 0) && r.ticks < 1000000u) {
        ln_motion_step(&m, goal, vmax, accel);
        r.ticks++;
        int32_t v = m.vel_m < 0 ? -m.vel_m : m.vel_m;
        if (v > r.peak_vel_m) {
            r.peak_vel_m = v;
        }
        if ((to >= from && m.pos_u > goal) || (to < from && m.pos_u < goal)) {
            r.overshoot = 1;
        }
    }
    return r;
}

static void isqrt(void)
{
    CHECK_EQ(ln_isqrt64(0), 0);
    CHECK_EQ(ln_isqrt64(1), 1);
    CHECK_EQ(ln_isqrt64(15), 3);
    CHECK_EQ(ln_isqrt64(16), 4);
    CHECK_EQ(ln_isqrt64(1000000000000ULL), 1000000);
    CHECK_EQ(ln_isqrt64(0xFFFFFFFFFFFFFFFFULL), 0xFFFFFFFFULL);
}

static void trapezoid(void)
{
    /* 9000 steps at 4000 steps/s, 20000 steps/s^2:
     * accelerate 4000/20000 = 0.2 s over 4000^2/(2*20000) = 400 steps,
     * decelerate the same, cruise (9000 - 800)/4000 = 2.05 s:
     * total 2.45 s = 2450 ticks. */
    run_t r = move(0, 9000, 4000, 20000);
    CHECK_NEAR(r.ticks, 2450, 1);
    CHECK_EQ(r.peak_vel_m, 4000 * 1000); /* reaches cruise, never above it */
    CHECK_EQ(r.overshoot, 0);
    /* Same backwards. */
    run_t b = move(9000, 0, 4000, 20000);
    CHECK_NEAR(b.ticks, 2450, 1);
    CHECK_EQ(b.peak_vel_m, 4000 * 1000);
    CHECK_EQ(b.overshoot, 0);
}

static void triangle(void)
{
    /* 400 steps at 20000 steps/s^2 with cruise 4000 out of reach: peak
     * sqrt(a d) = sqrt(20000*400) = 2828.4 steps/s, time 2 sqrt(d/a) =
     * 2 sqrt(0.02) = 0.28284 s = 283 ticks. */
    run_t r = move(-200, 200, 4000, 20000);
    CHECK_NEAR(r.ticks, 283, 1);
    CHECK(r.peak_vel_m <= 2829 * 1000);
    CHECK(r.peak_vel_m >= 2780 * 1000); /* within two ticks of acceleration */
    CHECK_EQ(r.overshoot, 0);
}

static void fast_and_slow_extremes(void)
{
    /* 65535 steps/s, 65535 steps/s^2 over 60000 steps: t_acc = 1 s,
     * d_acc = 32767.5 steps each side > 30000: triangle, peak
     * sqrt(65535*60000) = 62707 steps/s, time 2 sqrt(60000/65535) = 1.9137 s. */
    run_t r = move(-30000, 30000, 65535, 65535);
    CHECK_NEAR(r.ticks, 1914, 1);
    CHECK(r.peak_vel_m <= 62707 * 1000 + 1000);
    /* 1 step/s, 1 step/s^2 over 3 steps: t_acc 1 s (0.5 step), cruise
     * 2 steps = 2 s, total 4 s = 4000 ticks. */
    run_t s = move(0, 3, 1, 1);
    CHECK_NEAR(s.ticks, 4000, 1);
    CHECK_EQ(s.peak_vel_m, 1000);
}

static void one_step(void)
{
    /* 1 step, triangle: 2 sqrt(1/20000) s = 14.1 ms -> lands in the 15th tick. */
    run_t r = move(0, 1, 4000, 20000);
    CHECK_NEAR(r.ticks, 15, 1);
    CHECK_EQ(r.overshoot, 0);
}

static void very_long_move_does_not_overflow(void)
{
    /* From the far end of the int32 range: 4e15 micro-steps to go would overflow
     * a^2 + 8 a r in 64 bits; the profile must still simply accelerate. */
    ln_motor_t m;
    ln_motor_init(&m, -2000000000);
    for (int i = 1; i <= 100; i++) {
        ln_motion_step(&m, 2000000000LL * LN_USTEPS_PER_STEP, 65535, 65535);
        CHECK_EQ(m.vel_m, 65535 * i);
    }
    /* The nastiest distance: 8 a r just past 2^64, which wrapped would leave a^2 + a
     * little and a stopping speed of ~0 (the motor would never start). r =
     * ceil(2^64 / (8 * 65535)) = 35184908967937 micro-steps (35 million steps). */
    ln_motor_init(&m, 0);
    ln_motion_step(&m, 35184908967937LL, 65535, 65535);
    CHECK_EQ(m.vel_m, 65535);
}

static void zero_move(void)
{
    run_t r = move(123, 123, 4000, 20000);
    CHECK_EQ(r.ticks, 0);
}

static void speed_limit_lowered_mid_move(void)
{
    ln_motor_t m;
    ln_motor_init(&m, 0);
    int64_t goal = 20000 * LN_USTEPS_PER_STEP;
    for (int i = 0; i < 500; i++) {
        ln_motion_step(&m, goal, 4000, 20000);
    }
    CHECK_EQ(m.vel_m, 4000 * 1000);
    ln_motion_step(&m, goal, 1000, 20000); /* brakes at accel, not in one tick */
    CHECK_EQ(m.vel_m, 3980 * 1000);
    for (int i = 0; i < 200; i++) {
        ln_motion_step(&m, goal, 1000, 20000);
    }
    CHECK_EQ(m.vel_m, 1000 * 1000);
}

static void reversal_turns_smoothly(void)
{
    /* Cruising at +4000 steps/s when the goal jumps behind: it brakes at
     * 20000 steps/s^2 (0.2 s, 400 steps further) before coming back. */
    ln_motor_t m;
    ln_motor_init(&m, 0);
    for (int i = 0; i < 1000; i++) {
        ln_motion_step(&m, 100000 * LN_USTEPS_PER_STEP, 4000, 20000);
    }
    int32_t at = ln_motor_cmd_steps(&m);
    int32_t stop = ln_motor_stop_point(&m, 20000);
    CHECK_EQ(stop - at, 400);
    int32_t furthest = at;
    int64_t goal = 0;
    for (int i = 0; i < 10000 && (m.pos_u != goal || m.vel_m != 0); i++) {
        int32_t prev = m.vel_m;
        ln_motion_step(&m, goal, 4000, 20000);
        int32_t dv = m.vel_m - prev;
        CHECK(dv >= -20200 && dv <= 20200); /* |dv| <= accel (+1%) per tick, never a jump */
        if (ln_motor_cmd_steps(&m) > furthest) {
            furthest = ln_motor_cmd_steps(&m);
        }
    }
    CHECK_NEAR(furthest - at, 400, 1);
    CHECK_EQ(m.pos_u, 0);
}

static void clamp(void)
{
    bool c = false;
    CHECK_EQ(ln_clamp_limits(5, 0, 10, &c), 5);
    CHECK_EQ(c, false);
    CHECK_EQ(ln_clamp_limits(-5, 0, 10, &c), 0);
    CHECK_EQ(c, true);
    c = false;
    CHECK_EQ(ln_clamp_limits(50, 0, 10, &c), 10);
    CHECK_EQ(c, true);
    c = false;
    CHECK_EQ(ln_clamp_limits(50, 10, 0, &c), 10); /* inverted limits are swapped */
    CHECK_EQ(ln_clamp_limits(-32768, -9000, 9000, NULL), -9000);
}

static void stall_check(void)
{
    ln_motor_t m;
    ln_motor_init(&m, 0);
    int32_t allowed = ln_stall_allowance(4000); /* 32 + 2*(4+1) = 42 */
    CHECK_EQ(allowed, 42);
    m.pos_u = 100 * LN_USTEPS_PER_STEP; /* commanded 100, measured 0 */
    for (unsigned i = 1; i < LN_STALL_MS; i++) {
        CHECK(!ln_motor_check_stall(&m, 0, allowed));
    }
    CHECK(ln_motor_check_stall(&m, 0, allowed)); /* the 20th tick */
    CHECK_EQ(m.state, LN_MOTOR_STALLED);
    CHECK_EQ(ln_motor_cmd_steps(&m), 0); /* stopped where it really is */
    ln_motor_init(&m, 0);
    m.pos_u = 42 * LN_USTEPS_PER_STEP; /* within the allowance: never a stall */
    for (int i = 0; i < 100; i++) {
        CHECK(!ln_motor_check_stall(&m, 0, allowed));
    }
}

int main(void)
{
    RUN(isqrt);
    RUN(trapezoid);
    RUN(triangle);
    RUN(fast_and_slow_extremes);
    RUN(one_step);
    RUN(very_long_move_does_not_overflow);
    RUN(zero_move);
    RUN(speed_limit_lowered_mid_move);
    RUN(reversal_turns_smoothly);
    RUN(clamp);
    RUN(stall_check);
    return test_result();
}
