/* EEPROM image: round trip, blank, corruption fallback, save/restore. */
#include <string.h>

#include "fake_platform.h"
#include "lampnode/eeprom.h"
#include "test_util.h"

static ln_settings_t sample(void)
{
    ln_settings_t s;
    ln_settings_defaults(&s);
    s.unit_id = 42;
    s.baud_code = 2;
    s.motor_speed = 1234;
    s.motor_accel = 5678;
    s.watchdog_ms = 2500;
    s.safe_level = 999;
    s.lo[LN_MOTOR_CONE] = -100;
    s.hi[LN_MOTOR_CONE] = 5000;
    return s;
}

static void round_trip(void)
{
    ln_settings_t s = sample(), t;
    uint8_t img[LN_EEPROM_IMAGE_SIZE];
    ln_settings_encode(&s, img);
    CHECK_EQ(img[0], 'L');
    CHECK_EQ(img[1], 'N');
    CHECK_EQ(img[4], 42); /* unit id, low byte first */
    CHECK_EQ(ln_settings_decode(img, &t), LN_OK);
    CHECK(memcmp(&s, &t, sizeof s) == 0);
}

static void blank_is_defaults_without_fault(void)
{
    uint8_t img[LN_EEPROM_IMAGE_SIZE];
    memset(img, 0xFF, sizeof img);
    ln_settings_t t, d;
    ln_settings_defaults(&d);
    CHECK_EQ(ln_settings_decode(img, &t), LN_ERR_EEPROM_BLANK);
    CHECK(memcmp(&t, &d, sizeof t) == 0);
}

static void every_single_byte_corruption_is_detected(void)
{
    ln_settings_t s = sample(), t, d;
    ln_settings_defaults(&d);
    uint8_t img[LN_EEPROM_IMAGE_SIZE];
    ln_settings_encode(&s, img);
    for (unsigned i = 0; i < LN_EEPROM_IMAGE_SIZE; i++) {
        for (unsigned bit = 0; bit < 8; bit++) {
            img[i] ^= (uint8_t)(1u << bit);
            CHECK_EQ(ln_settings_decode(img, &t), LN_ERR_EEPROM_CORRUPT);
            CHECK(memcmp(&t, &d, sizeof t) == 0);
            img[i] ^= (uint8_t)(1u << bit);
        }
    }
}

static void out_of_range_with_good_crc_is_corrupt(void)
{
    ln_settings_t s = sample(), t;
    s.unit_id = 0; /* not a legal unit id */
    uint8_t img[LN_EEPROM_IMAGE_SIZE];
    ln_settings_encode(&s, img);
    CHECK_EQ(ln_settings_decode(img, &t), LN_ERR_EEPROM_CORRUPT);
    s = sample();
    s.baud_code = 9;
    ln_settings_encode(&s, img);
    CHECK_EQ(ln_settings_decode(img, &t), LN_ERR_EEPROM_CORRUPT);
    s = sample();
    s.lo[LN_MOTOR_CONE] = 5000; /* lo > hi: inverted limits */
    s.hi[LN_MOTOR_CONE] = 1000;
    ln_settings_encode(&s, img);
    CHECK_EQ(ln_settings_decode(img, &t), LN_ERR_EEPROM_CORRUPT);
    CHECK_EQ(t.lo[LN_MOTOR_CONE], 0); /* defaults */
    CHECK_EQ(t.hi[LN_MOTOR_CONE], 6000);
    s.lo[LN_MOTOR_CONE] = 1000; /* lo == hi is a legal (fixed) travel */
    ln_settings_encode(&s, img);
    CHECK_EQ(ln_settings_decode(img, &t), LN_OK);
}

static void node_corrupt_image_falls_back(void)
{
    fake_platform_t f;
    ln_node_t node;
    fake_init(&f, false);
    ln_settings_t s = sample();
    ln_settings_encode(&s, f.eeprom);
    f.eeprom[10] ^= 0x40; /* one flipped bit */
    ln_node_init(&node, &f.plat, 1);
    CHECK_EQ(node.unit_id, 1); /* the default, not 42 */
    CHECK_EQ(node.hr[LN_HR_MOTOR_SPEED], 4000);
    CHECK_EQ(ln_node_input(&node, LN_IR_FAULTS), 1u << LN_FAULT_EEPROM_CORRUPT);
    CHECK(ln_node_input(&node, LN_IR_STATUS) & (1u << LN_STATUS_FAULT));
    /* Clear faults clears it. */
    CHECK_EQ(fake_write(&f, &node, LN_HR_CONTROL, LN_CONTROL_CLEAR_FAULTS), 0);
    CHECK_EQ(ln_node_input(&node, LN_IR_FAULTS), 0);
    /* Unreadable EEPROM: same fallback. */
    fake_init(&f, false);
    f.eeprom_read_fails = true;
    ln_node_init(&node, &f.plat, 1);
    CHECK_EQ(ln_node_input(&node, LN_IR_FAULTS), 1u << LN_FAULT_EEPROM_CORRUPT);
    /* Blank EEPROM: defaults, no fault. */
    fake_init(&f, false);
    ln_node_init(&node, &f.plat, 1);
    CHECK_EQ(ln_node_input(&node, LN_IR_FAULTS), 0);
}

static void node_save_and_restart(void)
{
    fake_platform_t f;
    ln_node_t node;
    fake_init(&f, false);
    ln_node_init(&node, &f.plat, 1);
    CHECK_EQ(fake_write(&f, &node, LN_HR_UNIT_ID, 17), 0);
    CHECK_EQ(fake_write(&f, &node, LN_HR_CONE_HI, 4000), 0);
    CHECK_EQ(fake_write(&f, &node, LN_HR_WATCHDOG_MS, 1500), 0);
    CHECK_EQ(node.unit_id, 1); /* takes effect after save and restart */
    CHECK_EQ(fake_write(&f, &node, LN_HR_CONTROL, LN_CONTROL_SAVE), 0);
    /* "Power cycle": same EEPROM, fresh node. */
    ln_node_init(&node, &f.plat, 1);
    CHECK_EQ(node.unit_id, 17);
    CHECK_EQ(ln_reg_s16(node.hr[LN_HR_CONE_HI]), 4000);
    CHECK_EQ(node.hr[LN_HR_WATCHDOG_MS], 1500);
    CHECK_EQ(ln_node_input(&node, LN_IR_FAULTS), 0);
    /* The unsaved setpoints came back as defaults. */
    CHECK_EQ(ln_reg_s16(node.hr[LN_HR_CONE_SP]), 3000);
}

int main(void)
{
    RUN(round_trip);
    RUN(blank_is_defaults_without_fault);
    RUN(every_single_byte_corruption_is_detected);
    RUN(out_of_range_with_good_crc_is_corrupt);
    RUN(node_corrupt_image_falls_back);
    RUN(node_save_and_restart);
    return test_result();
}
