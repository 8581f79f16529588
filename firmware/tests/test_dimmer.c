/* Dimmer fades and the output curve, against hand-computed levels. */
#include "fake_platform.h"
#include "lampnode/dimmer.h"
#include "test_util.h"

static void ticks(ln_dimmer_t *d, int n)
{
    for (int i = 0; i < n; i++) {
        ln_dimmer_tick(d);
    }
}

static void linear_fade_up(void)
{
    ln_dimmer_t d;
    ln_dimmer_init(&d, 0);
    ln_dimmer_fade_to(&d, 60000, 1000); /* 60 per ms */
    ticks(&d, 250);
    CHECK_EQ(d.level, 15000);
    CHECK(ln_dimmer_fading(&d));
    ticks(&d, 749);
    CHECK_EQ(d.level, 59940);
    ticks(&d, 1);
    CHECK_EQ(d.level, 60000); /* exactly fade_ms ticks */
    CHECK(!ln_dimmer_fading(&d));
}

static void linear_fade_down_and_interrupted(void)
{
    ln_dimmer_t d;
    ln_dimmer_init(&d, 60000);
    ln_dimmer_fade_to(&d, 0, 300);
    ticks(&d, 100);
    CHECK_EQ(d.level, 40000);
    /* New fade from where it is: 40000 -> 50000 over 100 ms = 100 per ms. */
    ln_dimmer_fade_to(&d, 50000, 100);
    ticks(&d, 50);
    CHECK_EQ(d.level, 45000);
    ticks(&d, 50);
    CHECK_EQ(d.level, 50000);
}

static void zero_fade_is_immediate(void)
{
    ln_dimmer_t d;
    ln_dimmer_init(&d, 100);
    ln_dimmer_fade_to(&d, 65535, 0);
    CHECK_EQ(d.level, 65535);
    CHECK(!ln_dimmer_fading(&d));
}

static void curve(void)
{
    CHECK_EQ(ln_dimmer_curve(0), 0);
    CHECK_EQ(ln_dimmer_curve(65535), 65535);
    CHECK_EQ(ln_dimmer_curve(32768), 16384); /* 32768^2/65535 = 16384.25 */
    CHECK_EQ(ln_dimmer_curve(255), 1);       /* 65025/65535 = 0.992 -> 1 */
    uint16_t prev = 0;
    for (uint32_t l = 0; l <= 65535u; l += 97u) {
        uint16_t c = ln_dimmer_curve((uint16_t)l);
        CHECK(c >= prev); /* monotonic */
        prev = c;
    }
}

static void node_fade_after_commit(void)
{
    fake_platform_t f;
    ln_node_t node;
    fake_init(&f, false);
    ln_node_init(&node, &f.plat, 1);
    CHECK_EQ(fake_write(&f, &node, LN_HR_LEVEL_SP, 40000), 0);
    CHECK_EQ(fake_write(&f, &node, LN_HR_FADE_MS, 400), 0);
    CHECK_EQ(node.dimmer.level, 0); /* staged, not acted on */
    CHECK_EQ(fake_write(&f, &node, LN_HR_COMMIT, 1), 0);
    /* fake_request runs 5 ticks after the request. 100 per ms. */
    CHECK_EQ(ln_node_input(&node, LN_IR_LEVEL_OUT), 500);
    CHECK_EQ(ln_node_input(&node, LN_IR_LEVEL_TARGET), 40000);
    CHECK(ln_node_input(&node, LN_IR_STATUS) & (1u << LN_STATUS_FADING));
    fake_run_ms(&f, &node, 195);
    CHECK_EQ(ln_node_input(&node, LN_IR_LEVEL_OUT), 20000);
    CHECK_EQ(f.duty, ln_dimmer_curve(20000)); /* 6104 */
    fake_run_ms(&f, &node, 200);
    CHECK_EQ(ln_node_input(&node, LN_IR_LEVEL_OUT), 40000);
    CHECK(!(ln_node_input(&node, LN_IR_STATUS) & (1u << LN_STATUS_FADING)));
}

int main(void)
{
    RUN(linear_fade_up);
    RUN(linear_fade_down_and_interrupted);
    RUN(zero_fade_is_immediate);
    RUN(curve);
    RUN(node_fade_after_commit);
    return test_result();
}
