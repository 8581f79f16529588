/* Motion control of one motor: trapezoidal velocity profile, stall check.
 *
 * Integer units, chosen so that one 1 ms tick needs no division:
 *   position  pos_u   micro-steps (1e-6 step), int64
 *   velocity  vel_m   milli-steps per second (1e-3 step/s), int32
 *   speed     vmax    steps/s       (register motor_speed)
 *   accel     accel   steps/s^2     (register motor_accel)
 * In one tick the velocity changes by at most `accel` milli-steps/s and the
 * position by the mean of the old and new velocity in micro-steps (the unit
 * scale factors cancel: 1 milli-step/s for 1 ms is 1 micro-step). Each tick
 * the new velocity is min(v + a, vmax, v_stop) where v_stop is the fastest
 * speed from which braking at `accel` still ends on the goal; the final
 * tick lands on the target exactly. The sampled profile is the continuous
 * trapezoid (or triangle), so move times match t = d/v + v/a (or
 * 2 sqrt(d/a)) to a tick.
 */
#ifndef LAMPNODE_MOTION_H
#define LAMPNODE_MOTION_H

#include <stdbool.h>
#include <stdint.h>

#define LN_USTEPS_PER_STEP 1000000LL
#define LN_STALL_FOLLOW_STEPS 32 /* following error that counts as a stall ...   */
#define LN_STALL_MS 20u          /* ... when it lasts this many ticks            */
#define LN_HOME_SPEED_MAX 2000u  /* steps/s: homing runs at min(motor_speed, this) */
#define LN_HOME_OVERTRAVEL 1000  /* steps beyond (hi - lo) before homing gives up  */

typedef enum ln_motor_state {
    LN_MOTOR_IDLE = 0,  /* at target, or moving towards it */
    LN_MOTOR_HOMING = 1,
    LN_MOTOR_STALLED = 2
} ln_motor_state_t;

typedef struct ln_motor {
    int64_t pos_u;      /* commanded position, node coordinates, micro-steps */
    int32_t vel_m;      /* commanded velocity, milli-steps/s                 */
    int32_t target;     /* active target, steps                              */
    int32_t offset;     /* raw (platform) steps = node steps + offset         */
    int32_t measured;   /* last measured position, node steps                */
    int32_t home_goal;  /* homing gives up when it gets here                 */
    uint16_t lag_ms;    /* ticks the following error has exceeded the limit  */
    int8_t half;        /* odd half micro-step carried by the integration    */
    uint8_t state;      /* ln_motor_state_t */
    uint8_t homed;
} ln_motor_t;

/* Motor at rest at position `pos` steps, target = pos, not homed. */
void ln_motor_init(ln_motor_t *m, int32_t pos);

/* One 1 ms profile step towards goal_u (micro-steps). */
void ln_motion_step(ln_motor_t *m, int64_t goal_u, uint32_t vmax, uint32_t accel);

/* Commanded position in whole steps (rounded to nearest). */
int32_t ln_motor_cmd_steps(const ln_motor_t *m);

/* Is the motor still travelling (not at target, or velocity non-zero)? */
bool ln_motor_busy(const ln_motor_t *m);

/* The nearest whole-step position the motor can stop at with `accel`. */
int32_t ln_motor_stop_point(const ln_motor_t *m, uint32_t accel);

/* Following error allowed at cruise speed vmax (steps/s): the base
 * LN_STALL_FOLLOW_STEPS plus two ticks of travel, so a drive that lags the
 * command by a tick or two is not a stall. */
int32_t ln_stall_allowance(uint32_t vmax);

/* Feed the measured position (node steps). Returns true on the tick a stall
 * is detected: |commanded - measured| > allowed for LN_STALL_MS ticks. The
 * motor is then stopped where it really is (state LN_MOTOR_STALLED). */
bool ln_motor_check_stall(ln_motor_t *m, int32_t measured, int32_t allowed);

/* Clamp x to [lo, hi]; if lo > hi the two are swapped first (the node itself
 * refuses inverted limits, so it never relies on that). */
int32_t ln_clamp_limits(int32_t x, int32_t lo, int32_t hi, bool *clamped);

/* Integer square root, floor(sqrt(x)). */
uint64_t ln_isqrt64(uint64_t x);

#endif
