/* Persistent settings and their EEPROM image.
 *
 * Image layout (LN_EEPROM_IMAGE_SIZE = 38 bytes, little-endian words):
 *   0  'L' 'N'          magic
 *   2  1                layout version
 *   3  32               payload length in bytes
 *   4  unit_id, baud_code, motor_speed, motor_accel, watchdog_ms,
 *      safe_level, then lo, hi of each motor (s16) in motor order: 16 words
 *   36 CRC-16/MODBUS of bytes 0..35, low byte first
 * An all-0xFF image is blank (never saved): defaults, no fault. Anything
 * else that fails magic, version, length, CRC or a range check is corrupt:
 * defaults and fault bit eeprom_corrupt.
 */
#ifndef LAMPNODE_EEPROM_H
#define LAMPNODE_EEPROM_H

#include <stdint.h>

#include "lampnode/error.h"
#include "lampnode/regmap.h"

#define LN_EEPROM_IMAGE_SIZE 38u
#define LN_EEPROM_LAYOUT_VERSION 1u

typedef struct ln_settings {
    uint16_t unit_id;
    uint16_t baud_code;
    uint16_t motor_speed;
    uint16_t motor_accel;
    uint16_t watchdog_ms;
    uint16_t safe_level;
    int16_t lo[LN_MOTOR_COUNT];
    int16_t hi[LN_MOTOR_COUNT];
} ln_settings_t;

/* Register-map defaults. */
void ln_settings_defaults(ln_settings_t *s);

void ln_settings_encode(const ln_settings_t *s, uint8_t image[LN_EEPROM_IMAGE_SIZE]);

/* LN_OK, LN_ERR_EEPROM_BLANK or LN_ERR_EEPROM_CORRUPT; on any error *s is
 * set to the defaults. */
ln_err_t ln_settings_decode(const uint8_t image[LN_EEPROM_IMAGE_SIZE], ln_settings_t *s);

/* Baud rate of a baud_code (0=9600 ... 5=230400); 0 for a bad code. */
uint32_t ln_baud_of_code(uint16_t code);

#endif
