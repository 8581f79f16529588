/* Node behaviour: commit semantics, limits, homing, stall, stop. */
#include "fake_platform.h"
#include "test_util.h"

static fake_platform_t f;
static ln_node_t node;

static int32_t pos(int m)
{
    return ln_reg_s16(ln_node_input(&node, LN_IR_POS(m)));
}

static int32_t target(int m)
{
    return ln_reg_s16(ln_node_input(&node, LN_IR_TARGET(m)));
}

static unsigned status(void)
{
    return ln_node_input(&node, LN_IR_STATUS);
}

static void startup_homing_then_defaults(void)
{
    fake_init(&f, true); /* motors parked on their home switches (raw 0) */
    ln_node_init(&node, &f.plat, 1);
    CHECK(!(status() & (1u << LN_STATUS_HOMED)));
    fake_run_ms(&f, &node, 1);
    CHECK(status() & (1u << LN_STATUS_HOMED));
    /* Homed at the lower limits: doors -9000, cone 0. */
    CHECK_EQ(pos(LN_MOTOR_DOOR_X_MIN), -9000);
    CHECK_EQ(pos(LN_MOTOR_CONE), 0);
    CHECK_EQ(node.motors[LN_MOTOR_CONE].offset, 0);
    /* Then to the default setpoints: door_x_max -9000 -> 9000 takes
     * 0.2 + (18000 - 800)/4000 + 0.2 = 4.7 s. */
    CHECK_EQ(target(LN_MOTOR_DOOR_X_MAX), 9000);
    fake_run_ms(&f, &node, 4690);
    CHECK(status() & (1u << LN_STATUS_MOVING));
    fake_run_ms(&f, &node, 20);
    CHECK(!(status() & (1u << LN_STATUS_MOVING)));
    CHECK_EQ(pos(LN_MOTOR_DOOR_X_MAX), 9000);
    CHECK_EQ(pos(LN_MOTOR_DOOR_Y_MAX), 9000);
    CHECK_EQ(pos(LN_MOTOR_CONE), 3000);
    CHECK_EQ(ln_node_input(&node, LN_IR_FAULTS), 0);
    /* Raw step rate never exceeded motor_speed: 4 steps/ms (+1 rounding). */
    CHECK(f.max_step[LN_MOTOR_DOOR_X_MAX] <= 5);
}

static void homing_away_from_switch(void)
{
    fake_init(&f, true);
    f.raw_pos[LN_MOTOR_CONE] = 1000; /* 1000 steps above the switch */
    ln_node_init(&node, &f.plat, 1);
    /* Homing speed min(4000, 2000) = 2000 steps/s, accel 20000: 0.1 s to
     * speed (100 steps), then 900 steps at 2000/s = 0.45 s: ~550 ms. */
    fake_run_ms(&f, &node, 540);
    CHECK(!node.motors[LN_MOTOR_CONE].homed);
    fake_run_ms(&f, &node, 20);
    CHECK(node.motors[LN_MOTOR_CONE].homed);
    CHECK_EQ(node.motors[LN_MOTOR_CONE].offset, 0);
}

static void homing_fails_without_switch(void)
{
    fake_init(&f, true);
    f.raw_pos[LN_MOTOR_CONE] = 100000; /* far beyond the travel: never found */
    ln_node_init(&node, &f.plat, 1);
    fake_run_ms(&f, &node, 5000); /* span 6000 + 1000 over-travel at 2000/s */
    CHECK(!node.motors[LN_MOTOR_CONE].homed);
    CHECK(ln_node_input(&node, LN_IR_FAULTS) & (1u << LN_FAULT_STALL_CONE));
    CHECK(!(status() & (1u << LN_STATUS_HOMED)));
}

static void commit_is_atomic_and_staged(void)
{
    fake_init(&f, false);
    ln_node_init(&node, &f.plat, 1);
    fake_run_ms(&f, &node, 1000); /* cone to its default 3000 */
    CHECK_EQ(pos(LN_MOTOR_CONE), 3000);
    fake_write(&f, &node, LN_HR_CONE_SP, 1000);
    fake_write(&f, &node, LN_HR_DOOR_X_MIN_SP, ln_reg_raw(-1000));
    fake_run_ms(&f, &node, 500);
    CHECK_EQ(target(LN_MOTOR_CONE), 3000); /* staged only */
    CHECK_EQ(pos(LN_MOTOR_CONE), 3000);
    CHECK_EQ(fake_write(&f, &node, LN_HR_COMMIT, 99), 0);
    CHECK_EQ(ln_node_input(&node, LN_IR_COMMIT_SEQ), 99);
    CHECK_EQ(target(LN_MOTOR_CONE), 1000);
    CHECK_EQ(target(LN_MOTOR_DOOR_X_MIN), -1000);
    /* Both start together: 2000 steps (cone) and 8000 steps (door). */
    fake_run_ms(&f, &node, 2300);
    CHECK_EQ(pos(LN_MOTOR_CONE), 1000);
    CHECK_EQ(pos(LN_MOTOR_DOOR_X_MIN), -1000);
    CHECK_EQ(fake_read_holding(&f, &node, LN_HR_COMMIT), 99);
}

static void setpoints_clamped_to_limits(void)
{
    fake_init(&f, false);
    ln_node_init(&node, &f.plat, 1);
    fake_write(&f, &node, LN_HR_CONE_SP, 7000);            /* hi is 6000 */
    fake_write(&f, &node, LN_HR_DOOR_Y_MIN_LO, ln_reg_raw(-500));
    fake_write(&f, &node, LN_HR_DOOR_Y_MIN_SP, ln_reg_raw(-600));
    CHECK_EQ(ln_node_input(&node, LN_IR_FAULTS), 0);
    fake_write(&f, &node, LN_HR_COMMIT, 1);
    CHECK_EQ(target(LN_MOTOR_CONE), 6000);
    CHECK_EQ(target(LN_MOTOR_DOOR_Y_MIN), -500);
    CHECK_EQ(ln_node_input(&node, LN_IR_FAULTS), 1u << LN_FAULT_SETPOINT_CLAMPED);
    CHECK(status() & (1u << LN_STATUS_FAULT));
    fake_run_ms(&f, &node, 3000);
    CHECK_EQ(pos(LN_MOTOR_CONE), 6000);
    /* A commit within limits does not clear the latched bit; control bit1 does. */
    fake_write(&f, &node, LN_HR_CONE_SP, 10);
    fake_write(&f, &node, LN_HR_COMMIT, 2);
    CHECK(ln_node_input(&node, LN_IR_FAULTS) & (1u << LN_FAULT_SETPOINT_CLAMPED));
    fake_write(&f, &node, LN_HR_CONTROL, LN_CONTROL_CLEAR_FAULTS);
    CHECK_EQ(ln_node_input(&node, LN_IR_FAULTS), 0);
}

static void stall_detected_and_cleared(void)
{
    fake_init(&f, false);
    f.stalled[LN_MOTOR_DOOR_Y_MAX] = true;
    ln_node_init(&node, &f.plat, 1);
    fake_write(&f, &node, LN_HR_DOOR_Y_MAX_SP, 5000);
    fake_write(&f, &node, LN_HR_COMMIT, 1);
    /* Motor at 0 commanded to 5000 but not moving. The following error
     * passes 42 steps at ~65 ms (accelerating: 20000 t^2/2 = 42 at 65 ms),
     * then 20 ms more: ~85 ms; allow 120. */
    fake_run_ms(&f, &node, 120);
    CHECK_EQ(ln_node_input(&node, LN_IR_FAULTS), 1u << LN_FAULT_STALL_DOOR_Y_MAX);
    CHECK_EQ(pos(LN_MOTOR_DOOR_Y_MAX), 0);
    CHECK_EQ(node.motors[LN_MOTOR_DOOR_Y_MAX].state, LN_MOTOR_STALLED);
    /* The others still reach their targets. */
    fake_run_ms(&f, &node, 3000);
    CHECK_EQ(pos(LN_MOTOR_DOOR_X_MAX), 9000);
    CHECK(!(status() & (1u << LN_STATUS_MOVING))); /* a stalled motor is not moving */
    /* Free the motor and clear the fault: it resumes to its target. */
    f.stalled[LN_MOTOR_DOOR_Y_MAX] = false;
    fake_write(&f, &node, LN_HR_CONTROL, LN_CONTROL_CLEAR_FAULTS);
    fake_run_ms(&f, &node, 1700); /* 5000 steps: 0.2 + 4200/4000 + 0.2 = 1.45 s */
    CHECK_EQ(pos(LN_MOTOR_DOOR_Y_MAX), 5000);
    CHECK_EQ(ln_node_input(&node, LN_IR_FAULTS), 0);
}

static void stop_command(void)
{
    fake_init(&f, false);
    ln_node_init(&node, &f.plat, 1);
    fake_run_ms(&f, &node, 1000);
    fake_write(&f, &node, LN_HR_CONE_SP, 0);
    fake_write(&f, &node, LN_HR_COMMIT, 1);
    fake_run_ms(&f, &node, 390); /* +5 ms before the next request: 400 ms after commit,
                                   * 0.2 s ramp (400 steps) + 0.2 s at 4000/s (800) = 1200 */
    fake_write(&f, &node, LN_HR_CONTROL, LN_CONTROL_STOP);
    /* Stop point: 1200 + 400 braking = 1600 steps from 3000: 1400. */
    CHECK_NEAR(target(LN_MOTOR_CONE), 1400, 8);
    fake_run_ms(&f, &node, 300);
    CHECK_EQ(pos(LN_MOTOR_CONE), target(LN_MOTOR_CONE));
    CHECK(!(status() & (1u << LN_STATUS_MOVING)));
}

static void speed_register_is_respected(void)
{
    fake_init(&f, false);
    ln_node_init(&node, &f.plat, 1);
    fake_run_ms(&f, &node, 1000);
    fake_write(&f, &node, LN_HR_MOTOR_SPEED, 10000);
    fake_write(&f, &node, LN_HR_MOTOR_ACCEL, 50000);
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        f.max_step[m] = 0;
    }
    fake_write(&f, &node, LN_HR_CONE_SP, 0);
    fake_write(&f, &node, LN_HR_COMMIT, 1);
    /* 3000 steps: 0.2 s accel (1000 steps) each side, 1000 cruise = 0.1 s:
     * 0.5 s total. */
    fake_run_ms(&f, &node, 490);
    CHECK(status() & (1u << LN_STATUS_MOVING));
    fake_run_ms(&f, &node, 15);
    CHECK_EQ(pos(LN_MOTOR_CONE), 0);
    CHECK(f.max_step[LN_MOTOR_CONE] <= 11); /* 10 steps/ms (+1 rounding) */
    CHECK(f.max_step[LN_MOTOR_CONE] >= 10);
}

static void unit_id_override(void)
{
    fake_init(&f, false);
    ln_node_init(&node, &f.plat, 1);
    CHECK_EQ(ln_node_set_unit_id(&node, 0), LN_ERR_INVALID_ARG);
    CHECK_EQ(ln_node_set_unit_id(&node, 33), LN_OK);
    uint8_t resp[FAKE_TX_MAX];
    const uint8_t pdu[5] = {0x04, 0x00, 0x00, 0x00, 0x01};
    CHECK_EQ(fake_request(&f, &node, 1, pdu, 5, resp), 0);
    CHECK_EQ(fake_request(&f, &node, 33, pdu, 5, resp), 7);
    ln_platform_t broken = f.plat;
    broken.uart_write = NULL;
    CHECK_EQ(ln_node_init(&node, &broken, 1), LN_ERR_INVALID_ARG);
}

static void millis_only_platform(void)
{
    /* No micros(): frames still close on silence (t3.5 + 1 ms). */
    fake_init(&f, false);
    f.plat.micros = NULL;
    ln_node_init(&node, &f.plat, 1);
    CHECK_EQ(node.rtu.t35_us, 2750);
    CHECK_EQ(fake_read_input(&f, &node, LN_IR_DEVICE_ID), 19534);
}

static void rehome_on_command(void)
{
    fake_init(&f, true);
    ln_node_init(&node, &f.plat, 1);
    fake_write(&f, &node, LN_HR_MOTOR_SPEED, 20000);
    fake_write(&f, &node, LN_HR_MOTOR_ACCEL, 60000);
    fake_run_ms(&f, &node, 2000);
    CHECK_EQ(pos(LN_MOTOR_DOOR_X_MAX), 9000);
    CHECK_EQ(fake_write(&f, &node, LN_HR_CONTROL, LN_CONTROL_HOME), 0);
    CHECK(!(status() & (1u << LN_STATUS_HOMED)));
    CHECK(status() & (1u << LN_STATUS_MOVING));
    /* door_x_max: 18000 steps back to its switch at 2000 steps/s (~9 s), then 18000
     * steps out again at 20000 steps/s (~1.2 s). */
    fake_run_ms(&f, &node, 8000);
    CHECK(!node.motors[LN_MOTOR_DOOR_X_MAX].homed);
    fake_run_ms(&f, &node, 4000);
    CHECK(status() & (1u << LN_STATUS_HOMED));
    CHECK(!(status() & (1u << LN_STATUS_MOVING)));
    CHECK_EQ(pos(LN_MOTOR_DOOR_X_MAX), 9000);
    /* Homed at power-up on the switch at raw 0 = door lo -9000: offset 9000. The second
     * time the switch is seen within one tick of travel at 2000 steps/s (2 steps). */
    CHECK_NEAR(node.motors[LN_MOTOR_DOOR_X_MAX].offset, 9000, 2);
    CHECK_EQ(ln_node_input(&node, LN_IR_FAULTS), 0);
}

static void commit_during_homing_applies_after(void)
{
    fake_init(&f, true);
    f.raw_pos[LN_MOTOR_CONE] = 1000;
    ln_node_init(&node, &f.plat, 1);
    fake_write(&f, &node, LN_HR_CONE_SP, 2000);
    fake_write(&f, &node, LN_HR_COMMIT, 1);
    CHECK_EQ(target(LN_MOTOR_CONE), 2000);
    CHECK(!node.motors[LN_MOTOR_CONE].homed);
    fake_run_ms(&f, &node, 2000); /* ~0.55 s homing, then 0 -> 2000 in 0.7 s */
    CHECK(node.motors[LN_MOTOR_CONE].homed);
    CHECK_EQ(pos(LN_MOTOR_CONE), 2000);
    CHECK_EQ(f.raw_pos[LN_MOTOR_CONE], 2000); /* home = cone_lo = 0 = raw 0 */
}

static void broadcast_multi_write_and_commit(void)
{
    fake_init(&f, false);
    ln_node_init(&node, &f.plat, 1);
    uint8_t resp[FAKE_TX_MAX];
    /* level_sp = 1234, then commit 5 (registers 0 and 9 in two broadcasts) */
    const uint8_t lvl[10] = {0x10, 0x00, 0x00, 0x00, 0x01, 0x02, 0x04, 0xD2};
    CHECK_EQ(fake_request(&f, &node, 0, lvl, 8, resp), 0);
    const uint8_t cm[5] = {0x06, 0x00, LN_HR_COMMIT, 0x00, 0x05};
    CHECK_EQ(fake_request(&f, &node, 0, cm, 5, resp), 0);
    CHECK_EQ(ln_node_input(&node, LN_IR_COMMIT_SEQ), 5);
    CHECK_EQ(ln_node_input(&node, LN_IR_LEVEL_OUT), 1234);
}

int main(void)
{
    RUN(startup_homing_then_defaults);
    RUN(homing_away_from_switch);
    RUN(homing_fails_without_switch);
    RUN(commit_is_atomic_and_staged);
    RUN(setpoints_clamped_to_limits);
    RUN(stall_detected_and_cleared);
    RUN(stop_command);
    RUN(speed_register_is_respected);
    RUN(unit_id_override);
    RUN(millis_only_platform);
    RUN(rehome_on_command);
    RUN(commit_during_homing_applies_after);
    RUN(broadcast_multi_write_and_commit);
    return test_result();
}
