/* Every function code and every exception, through the node's Modbus path. */
#include <string.h>

#include "fake_platform.h"
#include "test_util.h"

static fake_platform_t f;
static ln_node_t node;
static uint8_t resp[FAKE_TX_MAX];

static void setup(void)
{
    fake_init(&f, false);
    CHECK_EQ(ln_node_init(&node, &f.plat, 0x00012345u), LN_OK);
}

static size_t req(const uint8_t *pdu, size_t n)
{
    return fake_request(&f, &node, 1, pdu, n, resp);
}

static uint16_t word(size_t i) /* i-th register of a read response */
{
    return (uint16_t)((resp[3 + 2 * i] << 8) | resp[4 + 2 * i]);
}

/* Expect exception `code` to function `fc`: unit, fc|0x80, code, CRC. */
static void expect_exception(const uint8_t *pdu, size_t n, uint8_t code, int line)
{
    size_t got = req(pdu, n);
    if (got != 5u || resp[1] != (uint8_t)(pdu[0] | 0x80u) || resp[2] != code) {
        printf("  (expectation from line %d)\n", line);
    }
    CHECK_EQ(got, 5);
    CHECK_EQ(resp[1], pdu[0] | 0x80u);
    CHECK_EQ(resp[2], code);
}
#define EXPECT_EXC(code, ...)                                                              \
    do {                                                                                   \
        const uint8_t p_[] = {__VA_ARGS__};                                                \
        expect_exception(p_, sizeof p_, code, __LINE__);                                   \
    } while (0)

static void fc03_reads_defaults(void)
{
    setup();
    const uint8_t pdu[5] = {0x03, 0x00, 0x00, 0x00, LN_HR_COUNT};
    CHECK_EQ(req(pdu, 5), 3 + 2 * LN_HR_COUNT + 2);
    CHECK_EQ(resp[1], 0x03);
    CHECK_EQ(resp[2], 2 * LN_HR_COUNT);
    for (unsigned a = 0; a < LN_HR_COUNT; a++) {
        CHECK_EQ(word(a), ln_reg_raw(ln_holding_regs[a].def));
    }
    CHECK_EQ(word(LN_HR_DOOR_X_MIN_SP), 0xDCD8); /* -9000 as two's complement */
    CHECK_EQ(word(LN_HR_MOTOR_SPEED), 4000);
}

static void fc03_exceptions(void)
{
    setup();
    EXPECT_EXC(0x03, 0x03, 0x00, 0x00, 0x00, 0x00);    /* count 0 */
    EXPECT_EXC(0x03, 0x03, 0x00, 0x00, 0x00, 126);     /* count 126 > 125 */
    EXPECT_EXC(0x02, 0x03, 0x00, 25, 0x00, 2);         /* 25..26: past the end */
    EXPECT_EXC(0x02, 0x03, 0x00, 26, 0x00, 1);         /* first address past the end */
    EXPECT_EXC(0x02, 0x03, 0xFF, 0xFF, 0x00, 1);       /* 65535 */
    EXPECT_EXC(0x02, 0x03, 0x00, 0x00, 0x00, 125);     /* legal count, too many regs */
    /* A full read of 0..25 is fine: every address exists (incl. reserved_15). */
    const uint8_t ok[5] = {0x03, 0x00, 15, 0x00, 1};
    CHECK_EQ(req(ok, 5), 7);
    CHECK_EQ(word(0), 0);
}

static void fc04_identity_and_exceptions(void)
{
    setup();
    const uint8_t pdu[5] = {0x04, 0x00, 0x00, 0x00, LN_IR_COUNT};
    CHECK_EQ(req(pdu, 5), 3 + 2 * LN_IR_COUNT + 2);
    CHECK_EQ(word(LN_IR_DEVICE_ID), 19534);
    CHECK_EQ(word(LN_IR_FW_VERSION), 0x0100);
    CHECK_EQ(word(LN_IR_REGMAP_VERSION), 1);
    CHECK_EQ(word(LN_IR_SERIAL_HI), 0x0001);
    CHECK_EQ(word(LN_IR_SERIAL_LO), 0x2345);
    CHECK_EQ(word(LN_IR_COMMIT_SEQ), 0);
    CHECK_EQ(word(LN_IR_FAULTS), 0);
    /* No home switches on this platform: homed at once. */
    CHECK(word(LN_IR_STATUS) & (1u << LN_STATUS_HOMED));
    EXPECT_EXC(0x02, 0x04, 0x00, 20, 0x00, 1);
    EXPECT_EXC(0x02, 0x04, 0x00, 10, 0x00, 11);
    EXPECT_EXC(0x03, 0x04, 0x00, 0x00, 0x00, 0x00);
    EXPECT_EXC(0x03, 0x04, 0x00, 0x00, 0x00, 0x7E);
}

static void fc06_write_single(void)
{
    setup();
    const uint8_t pdu[5] = {0x06, 0x00, LN_HR_FADE_MS, 0x03, 0xE8}; /* 1000 */
    CHECK_EQ(req(pdu, 5), 8);
    CHECK(memcmp(resp + 1, pdu, 5) == 0); /* echo */
    CHECK_EQ(node.hr[LN_HR_FADE_MS], 1000);
    /* s16 write: door_x_min_sp = -1234 (0xFB2E) */
    const uint8_t neg[5] = {0x06, 0x00, LN_HR_DOOR_X_MIN_SP, 0xFB, 0x2E};
    CHECK_EQ(req(neg, 5), 8);
    CHECK_EQ(ln_reg_s16(node.hr[LN_HR_DOOR_X_MIN_SP]), -1234);
    /* reserved_15: 0 accepted, anything else refused */
    const uint8_t r0[5] = {0x06, 0x00, 15, 0x00, 0x00};
    CHECK_EQ(req(r0, 5), 8);
}

static void fc06_exceptions(void)
{
    setup();
    EXPECT_EXC(0x02, 0x06, 0x00, 26, 0x00, 0x00);         /* past the end */
    EXPECT_EXC(0x02, 0x06, 0xFF, 0xFF, 0x00, 0x00);
    EXPECT_EXC(0x03, 0x06, 0x00, LN_HR_COMMIT, 0x00, 0x00); /* commit 0 refused */
    EXPECT_EXC(0x03, 0x06, 0x00, 15, 0x00, 0x01);         /* reserved_15 != 0 */
    EXPECT_EXC(0x03, 0x06, 0x00, LN_HR_CONTROL, 0x00, 16); /* control max 15 */
    EXPECT_EXC(0x03, 0x06, 0x00, LN_HR_UNIT_ID, 0x00, 0);
    EXPECT_EXC(0x03, 0x06, 0x00, LN_HR_UNIT_ID, 0x00, 248);
    EXPECT_EXC(0x03, 0x06, 0x00, LN_HR_BAUD_CODE, 0x00, 6);
    EXPECT_EXC(0x03, 0x06, 0x00, LN_HR_MOTOR_SPEED, 0x00, 0);
    EXPECT_EXC(0x03, 0x06, 0x00, LN_HR_MOTOR_ACCEL, 0x00, 0);
    EXPECT_EXC(0x03, 0x06, 0x00, LN_HR_FADE_MS, 0x00);     /* PDU too short (silence-framed) */
    CHECK_EQ(node.commit_seq, 0);
    CHECK_EQ(node.hr[LN_HR_UNIT_ID], 1);
}

static void fc16_write_multiple(void)
{
    setup();
    /* fade_ms = 100, motor_speed = 5000 */
    const uint8_t pdu[10] = {0x10, 0x00, LN_HR_FADE_MS, 0x00, 0x02, 0x04, 0x00, 100, 0x13, 0x88};
    CHECK_EQ(req(pdu, sizeof pdu), 8);
    CHECK_EQ(resp[1], 0x10);
    CHECK_EQ((resp[2] << 8) | resp[3], LN_HR_FADE_MS);
    CHECK_EQ((resp[4] << 8) | resp[5], 2);
    CHECK_EQ(node.hr[LN_HR_FADE_MS], 100);
    CHECK_EQ(node.hr[LN_HR_MOTOR_SPEED], 5000);

    /* Stage level and cone and commit in one request (registers 0..9). */
    uint8_t all[6 + 20] = {0x10, 0x00, 0x00, 0x00, 10, 20};
    const uint16_t v[10] = {30000, ln_reg_raw(-100), 200, ln_reg_raw(-300), 400, 1500,
                            0,     4000,            20000, 7};
    for (int i = 0; i < 10; i++) {
        all[6 + 2 * i] = (uint8_t)(v[i] >> 8);
        all[7 + 2 * i] = (uint8_t)v[i];
    }
    CHECK_EQ(req(all, sizeof all), 8);
    CHECK_EQ(ln_node_input(&node, LN_IR_COMMIT_SEQ), 7);
    CHECK_EQ(ln_node_input(&node, LN_IR_LEVEL_TARGET), 30000);
    CHECK_EQ(ln_reg_s16(ln_node_input(&node, LN_IR_TARGET(LN_MOTOR_CONE))), 1500);
    CHECK_EQ(ln_reg_s16(ln_node_input(&node, LN_IR_TARGET(LN_MOTOR_DOOR_X_MIN))), -100);
    CHECK_EQ(node.hr[LN_HR_COMMIT], 7); /* reads back the last value written */
}

static void fc16_exceptions(void)
{
    setup();
    EXPECT_EXC(0x03, 0x10, 0x00, 0x00, 0x00, 0x00, 0x00);              /* count 0 */
    EXPECT_EXC(0x03, 0x10, 0x00, 0x00, 0x00, 124, 0x02, 0x00, 0x00);   /* count 124 */
    EXPECT_EXC(0x03, 0x10, 0x00, 0x00, 0x00, 0x02, 0x02, 0x00, 0x00);  /* bytes != 2*count */
    EXPECT_EXC(0x02, 0x10, 0x00, 25, 0x00, 0x02, 0x04, 0, 0, 0, 0);    /* 25..26 */
    /* One bad value refuses the whole request: nothing is written. */
    EXPECT_EXC(0x03, 0x10, 0x00, LN_HR_FADE_MS, 0x00, 0x02, 0x04, 0x00, 55, 0x00, 0x00);
    CHECK_EQ(node.hr[LN_HR_FADE_MS], 0);
    CHECK_EQ(node.hr[LN_HR_MOTOR_SPEED], 4000);
}

static void inverted_limits_refused(void)
{
    setup();
    /* cone_hi = 1000 (0x03E8) is fine with cone_lo = 0; then cone_lo = 5000 would
     * invert them: exception 03, nothing written. */
    const uint8_t hi[5] = {0x06, 0x00, LN_HR_CONE_HI, 0x03, 0xE8};
    CHECK_EQ(req(hi, 5), 8);
    EXPECT_EXC(0x03, 0x06, 0x00, LN_HR_CONE_LO, 0x13, 0x88);
    CHECK_EQ(node.hr[LN_HR_CONE_LO], 0);
    /* Both in one FC16: judged on the values after the whole write. */
    EXPECT_EXC(0x03, 0x10, 0x00, LN_HR_CONE_LO, 0x00, 0x02, 0x04, 0x13, 0x88, 0x03, 0xE8);
    CHECK_EQ(node.hr[LN_HR_CONE_HI], 1000);
    /* Moving the window past the old hi in one request is fine (lo 2000, hi 5000). */
    const uint8_t both[10] = {0x10, 0x00, LN_HR_CONE_LO, 0x00, 0x02, 0x04, 0x07, 0xD0, 0x13, 0x88};
    CHECK_EQ(req(both, 10), 8);
    CHECK_EQ(node.hr[LN_HR_CONE_LO], 2000);
    CHECK_EQ(node.hr[LN_HR_CONE_HI], 5000);
    /* A setpoint of 3000 committed now lies inside: no clamp. */
    const uint8_t sp[5] = {0x06, 0x00, LN_HR_CONE_SP, 0x0B, 0xB8};
    const uint8_t commit[5] = {0x06, 0x00, LN_HR_COMMIT, 0x00, 0x01};
    CHECK_EQ(req(sp, 5), 8);
    CHECK_EQ(req(commit, 5), 8);
    CHECK_EQ(ln_reg_s16(ln_node_input(&node, LN_IR_TARGET(LN_MOTOR_CONE))), 3000);
    CHECK_EQ(ln_node_input(&node, LN_IR_FAULTS), 0);
}

static void fc08_echo(void)
{
    setup();
    const uint8_t pdu[5] = {0x08, 0x00, 0x00, 0x12, 0x34};
    CHECK_EQ(req(pdu, 5), 8);
    CHECK(memcmp(resp + 1, pdu, 5) == 0);
    /* Longer query data: framed by silence, echoed whole. */
    const uint8_t longer[9] = {0x08, 0x00, 0x00, 0xA5, 0x5A, 0x01, 0x02, 0x03, 0x04};
    CHECK_EQ(req(longer, 9), 12);
    CHECK(memcmp(resp + 1, longer, 9) == 0);
    EXPECT_EXC(0x01, 0x08, 0x00, 0x01, 0x00, 0x00); /* sub-function 1 unsupported */
}

static void unsupported_function_codes(void)
{
    setup();
    EXPECT_EXC(0x01, 0x01, 0x00, 0x00, 0x00, 0x01); /* read coils */
    EXPECT_EXC(0x01, 0x05, 0x00, 0x00, 0xFF, 0x00); /* write coil */
    EXPECT_EXC(0x01, 0x2B, 0x0E, 0x01, 0x00);       /* read device id (silence-framed) */
    EXPECT_EXC(0x01, 0x11);                         /* report server id */
}

static void device_failure_on_save(void)
{
    setup();
    f.eeprom_write_fails = true;
    EXPECT_EXC(0x04, 0x06, 0x00, LN_HR_CONTROL, 0x00, LN_CONTROL_SAVE);
    f.eeprom_write_fails = false;
    const uint8_t ok[5] = {0x06, 0x00, LN_HR_CONTROL, 0x00, LN_CONTROL_SAVE};
    CHECK_EQ(req(ok, 5), 8);
    CHECK_EQ(f.eeprom[0], 'L');
    CHECK_EQ(node.hr[LN_HR_CONTROL], 0); /* control reads back 0 */
}

int main(void)
{
    RUN(fc03_reads_defaults);
    RUN(fc03_exceptions);
    RUN(fc04_identity_and_exceptions);
    RUN(fc06_write_single);
    RUN(fc06_exceptions);
    RUN(fc16_write_multiple);
    RUN(fc16_exceptions);
    RUN(inverted_limits_refused);
    RUN(fc08_echo);
    RUN(unsupported_function_codes);
    RUN(device_failure_on_save);
    return test_result();
}
