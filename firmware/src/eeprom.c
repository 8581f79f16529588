#include "lampnode/eeprom.h"

#include "lampnode/crc16.h"

#define PAYLOAD_WORDS 16u
#define PAYLOAD_BYTES (2u * PAYLOAD_WORDS)
#define CRC_AT (4u + PAYLOAD_BYTES)

void ln_settings_defaults(ln_settings_t *s)
{
    s->unit_id = (uint16_t)ln_holding_regs[LN_HR_UNIT_ID].def;
    s->baud_code = (uint16_t)ln_holding_regs[LN_HR_BAUD_CODE].def;
    s->motor_speed = (uint16_t)ln_holding_regs[LN_HR_MOTOR_SPEED].def;
    s->motor_accel = (uint16_t)ln_holding_regs[LN_HR_MOTOR_ACCEL].def;
    s->watchdog_ms = (uint16_t)ln_holding_regs[LN_HR_WATCHDOG_MS].def;
    s->safe_level = (uint16_t)ln_holding_regs[LN_HR_SAFE_LEVEL].def;
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        s->lo[m] = (int16_t)ln_holding_regs[LN_HR_LO(m)].def;
        s->hi[m] = (int16_t)ln_holding_regs[LN_HR_HI(m)].def;
    }
}

static void to_words(const ln_settings_t *s, uint16_t w[PAYLOAD_WORDS])
{
    w[0] = s->unit_id;
    w[1] = s->baud_code;
    w[2] = s->motor_speed;
    w[3] = s->motor_accel;
    w[4] = s->watchdog_ms;
    w[5] = s->safe_level;
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        w[6 + 2 * m] = ln_reg_raw(s->lo[m]);
        w[7 + 2 * m] = ln_reg_raw(s->hi[m]);
    }
}

void ln_settings_encode(const ln_settings_t *s, uint8_t image[LN_EEPROM_IMAGE_SIZE])
{
    uint16_t w[PAYLOAD_WORDS];
    to_words(s, w);
    image[0] = 'L';
    image[1] = 'N';
    image[2] = LN_EEPROM_LAYOUT_VERSION;
    image[3] = PAYLOAD_BYTES;
    for (unsigned i = 0; i < PAYLOAD_WORDS; i++) {
        image[4 + 2 * i] = (uint8_t)(w[i] & 0xFFu);
        image[5 + 2 * i] = (uint8_t)(w[i] >> 8);
    }
    uint16_t crc = ln_crc16(image, CRC_AT);
    image[CRC_AT] = (uint8_t)(crc & 0xFFu);
    image[CRC_AT + 1] = (uint8_t)(crc >> 8);
}

ln_err_t ln_settings_decode(const uint8_t image[LN_EEPROM_IMAGE_SIZE], ln_settings_t *s)
{
    ln_settings_defaults(s);
    int blank = 1;
    for (unsigned i = 0; i < LN_EEPROM_IMAGE_SIZE; i++) {
        if (image[i] != 0xFFu) {
            blank = 0;
            break;
        }
    }
    if (blank) {
        return LN_ERR_EEPROM_BLANK;
    }
    if (image[0] != 'L' || image[1] != 'N' || image[2] != LN_EEPROM_LAYOUT_VERSION ||
        image[3] != PAYLOAD_BYTES) {
        return LN_ERR_EEPROM_CORRUPT;
    }
    uint16_t crc = ln_crc16(image, CRC_AT);
    if (image[CRC_AT] != (uint8_t)(crc & 0xFFu) || image[CRC_AT + 1] != (uint8_t)(crc >> 8)) {
        return LN_ERR_EEPROM_CORRUPT;
    }
    uint16_t w[PAYLOAD_WORDS];
    for (unsigned i = 0; i < PAYLOAD_WORDS; i++) {
        w[i] = (uint16_t)(image[4 + 2 * i] | (image[5 + 2 * i] << 8));
    }
    /* Each word must be a value its register accepts. */
    static const uint16_t reg_of_word[6] = {
        LN_HR_UNIT_ID,     LN_HR_BAUD_CODE,   LN_HR_MOTOR_SPEED,
        LN_HR_MOTOR_ACCEL, LN_HR_WATCHDOG_MS, LN_HR_SAFE_LEVEL,
    };
    for (unsigned i = 0; i < 6u; i++) {
        if (!ln_holding_value_ok(reg_of_word[i], w[i])) {
            return LN_ERR_EEPROM_CORRUPT;
        }
    }
    s->unit_id = w[0];
    s->baud_code = w[1];
    s->motor_speed = w[2];
    s->motor_accel = w[3];
    s->watchdog_ms = w[4];
    s->safe_level = w[5];
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        if (ln_reg_s16(w[6 + 2 * m]) > ln_reg_s16(w[7 + 2 * m])) {
            ln_settings_defaults(s); /* inverted limits: the node never writes them */
            return LN_ERR_EEPROM_CORRUPT;
        }
        s->lo[m] = (int16_t)ln_reg_s16(w[6 + 2 * m]);
        s->hi[m] = (int16_t)ln_reg_s16(w[7 + 2 * m]);
    }
    return LN_OK;
}

uint32_t ln_baud_of_code(uint16_t code)
{
    static const uint32_t bauds[6] = {9600u, 19200u, 38400u, 57600u, 115200u, 230400u};
    return code < 6u ? bauds[code] : 0u;
}
