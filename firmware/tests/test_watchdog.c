/* Watchdog expiry: lamp fades to safe_level, motors stop, status bit. */
#include "fake_platform.h"
#include "lampnode/watchdog.h"
#include "test_util.h"

static void unit_expiry(void)
{
    ln_watchdog_t w;
    ln_watchdog_init(&w);
    for (int i = 1; i < 100; i++) {
        CHECK(!ln_watchdog_tick(&w, 100));
    }
    CHECK(ln_watchdog_tick(&w, 100)); /* the 100th tick */
    CHECK(w.tripped);
    CHECK(!ln_watchdog_tick(&w, 100)); /* trips once */
    ln_watchdog_feed(&w);
    CHECK(w.tripped); /* feeding does not re-arm */
    ln_watchdog_reset(&w);
    CHECK(!w.tripped);
}

static void feeding_keeps_it_quiet(void)
{
    ln_watchdog_t w;
    ln_watchdog_init(&w);
    for (int i = 0; i < 1000; i++) {
        if (i % 99 == 0) {
            ln_watchdog_feed(&w);
        }
        CHECK(!ln_watchdog_tick(&w, 100));
    }
}

static void disabled(void)
{
    ln_watchdog_t w;
    ln_watchdog_init(&w);
    for (int i = 0; i < 70000; i++) {
        CHECK(!ln_watchdog_tick(&w, 0));
    }
}

static void node_watchdog(void)
{
    fake_platform_t f;
    ln_node_t node;
    fake_init(&f, false);
    ln_node_init(&node, &f.plat, 1);
    /* Lamp at 50000, cone heading from 3000 to -> 6000, then silence. */
    fake_write(&f, &node, LN_HR_LEVEL_SP, 50000);
    fake_write(&f, &node, LN_HR_SAFE_LEVEL, 10000);
    fake_write(&f, &node, LN_HR_FADE_MS, 100);
    fake_write(&f, &node, LN_HR_CONE_SP, 6000);
    fake_run_ms(&f, &node, 1000); /* initial move 0 -> 3000 done (950 ms) */
    fake_write(&f, &node, LN_HR_WATCHDOG_MS, 300);
    fake_write(&f, &node, LN_HR_COMMIT, 1);
    /* The last frame was 5 ms ago. Motion: after 295 ms more the cone is
     * cruising at 4000 steps/s; at the trip it brakes (400 steps). */
    fake_run_ms(&f, &node, 294);
    CHECK(!(ln_node_input(&node, LN_IR_STATUS) & (1u << LN_STATUS_WATCHDOG_TRIPPED)));
    CHECK_EQ(ln_node_input(&node, LN_IR_LEVEL_OUT), 50000);
    fake_run_ms(&f, &node, 1);
    uint16_t st = ln_node_input(&node, LN_IR_STATUS);
    CHECK(st & (1u << LN_STATUS_WATCHDOG_TRIPPED));
    int32_t stop_target = ln_reg_s16(ln_node_input(&node, LN_IR_TARGET(LN_MOTOR_CONE)));
    /* Started at 3000 at t=0 (commit, 5 ms before the write returned):
     * at 300 ms: 0.2 s accel (400 steps) + 0.1 s cruise (400) = 3800;
     * stop point 3800 + 400 = 4200. */
    CHECK_NEAR(stop_target, 4200, 8);
    fake_run_ms(&f, &node, 400);
    CHECK_EQ(ln_reg_s16(ln_node_input(&node, LN_IR_POS(LN_MOTOR_CONE))), stop_target);
    CHECK(!(ln_node_input(&node, LN_IR_STATUS) & (1u << LN_STATUS_MOVING)));
    CHECK_EQ(ln_node_input(&node, LN_IR_LEVEL_OUT), 10000); /* faded to safe_level */
    /* A frame alone does not re-arm; a commit does. */
    fake_read_input(&f, &node, LN_IR_STATUS);
    CHECK(ln_node_input(&node, LN_IR_STATUS) & (1u << LN_STATUS_WATCHDOG_TRIPPED));
    fake_write(&f, &node, LN_HR_COMMIT, 2);
    CHECK(!(ln_node_input(&node, LN_IR_STATUS) & (1u << LN_STATUS_WATCHDOG_TRIPPED)));
}

static void foreign_and_bad_frames_do_not_feed(void)
{
    fake_platform_t f;
    ln_node_t node;
    fake_init(&f, false);
    ln_node_init(&node, &f.plat, 1);
    fake_write(&f, &node, LN_HR_WATCHDOG_MS, 100);
    uint8_t resp[FAKE_TX_MAX];
    const uint8_t pdu[5] = {0x03, 0x00, 0x00, 0x00, 0x01};
    for (int i = 0; i < 12; i++) {
        fake_request(&f, &node, 9, pdu, 5, resp); /* 10 ms each, unit 9 */
    }
    CHECK(node.watchdog.tripped);
    /* Broadcast counts as addressed to us. */
    fake_init(&f, false);
    ln_node_init(&node, &f.plat, 1);
    fake_write(&f, &node, LN_HR_WATCHDOG_MS, 100);
    const uint8_t wr[5] = {0x06, 0x00, LN_HR_FADE_MS, 0x00, 0x00};
    for (int i = 0; i < 30; i++) {
        fake_request(&f, &node, 0, wr, 5, resp);
    }
    CHECK(!node.watchdog.tripped);
}

int main(void)
{
    RUN(unit_expiry);
    RUN(feeding_keeps_it_quiet);
    RUN(disabled);
    RUN(node_watchdog);
    RUN(foreign_and_bad_frames_do_not_feed);
    return test_result();
}
