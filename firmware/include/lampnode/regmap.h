/* The lamp-node register map, written out in C.
 *
 * rig/registers.json is the single source of truth; this table is checked
 * against it by the ctest `regmap_matches_json` (tools/check_regmap.py reads
 * the JSON and the output of the `regmap-dump` program built from this
 * table; any difference in a name, address, type, default, range, bit or
 * exception code fails the test).
 *
 * Addresses are Modbus protocol addresses (0-based). Signed (s16) registers
 * travel as their two's-complement u16.
 */
#ifndef LAMPNODE_REGMAP_H
#define LAMPNODE_REGMAP_H

#include <stdint.h>

#define LN_DEVICE_ID 19534u      /* 0x4C4E "LN" */
#define LN_REGMAP_VERSION 1u
#define LN_FW_VERSION 0x0100u    /* major*256 + minor: 1.0 */

/* Motors, in register order. */
enum ln_motor_id {
    LN_MOTOR_DOOR_X_MIN = 0,
    LN_MOTOR_DOOR_X_MAX = 1,
    LN_MOTOR_DOOR_Y_MIN = 2,
    LN_MOTOR_DOOR_Y_MAX = 3,
    LN_MOTOR_CONE = 4,
    LN_MOTOR_COUNT = 5
};

/* Holding registers (FC03 read, FC06/FC16 write). */
enum ln_holding_reg {
    LN_HR_LEVEL_SP = 0,
    LN_HR_DOOR_X_MIN_SP = 1,
    LN_HR_DOOR_X_MAX_SP = 2,
    LN_HR_DOOR_Y_MIN_SP = 3,
    LN_HR_DOOR_Y_MAX_SP = 4,
    LN_HR_CONE_SP = 5,
    LN_HR_FADE_MS = 6,
    LN_HR_MOTOR_SPEED = 7,
    LN_HR_MOTOR_ACCEL = 8,
    LN_HR_COMMIT = 9,
    LN_HR_WATCHDOG_MS = 10,
    LN_HR_SAFE_LEVEL = 11,
    LN_HR_CONTROL = 12,
    LN_HR_UNIT_ID = 13,
    LN_HR_BAUD_CODE = 14,
    LN_HR_RESERVED_15 = 15,
    LN_HR_DOOR_X_MIN_LO = 16,
    LN_HR_DOOR_X_MIN_HI = 17,
    LN_HR_DOOR_X_MAX_LO = 18,
    LN_HR_DOOR_X_MAX_HI = 19,
    LN_HR_DOOR_Y_MIN_LO = 20,
    LN_HR_DOOR_Y_MIN_HI = 21,
    LN_HR_DOOR_Y_MAX_LO = 22,
    LN_HR_DOOR_Y_MAX_HI = 23,
    LN_HR_CONE_LO = 24,
    LN_HR_CONE_HI = 25,
    LN_HR_COUNT = 26
};
#define LN_HR_SP(motor) ((uint16_t)(LN_HR_DOOR_X_MIN_SP + (motor)))
#define LN_HR_LO(motor) ((uint16_t)(LN_HR_DOOR_X_MIN_LO + 2 * (motor)))
#define LN_HR_HI(motor) ((uint16_t)(LN_HR_DOOR_X_MIN_LO + 2 * (motor) + 1))

/* Input registers (FC04 read). */
enum ln_input_reg {
    LN_IR_DEVICE_ID = 0,
    LN_IR_FW_VERSION = 1,
    LN_IR_REGMAP_VERSION = 2,
    LN_IR_SERIAL_HI = 3,
    LN_IR_SERIAL_LO = 4,
    LN_IR_STATUS = 5,
    LN_IR_FAULTS = 6,
    LN_IR_LEVEL_OUT = 7,
    LN_IR_DOOR_X_MIN_POS = 8,
    LN_IR_DOOR_X_MAX_POS = 9,
    LN_IR_DOOR_Y_MIN_POS = 10,
    LN_IR_DOOR_Y_MAX_POS = 11,
    LN_IR_CONE_POS = 12,
    LN_IR_COMMIT_SEQ = 13,
    LN_IR_LEVEL_TARGET = 14,
    LN_IR_DOOR_X_MIN_TARGET = 15,
    LN_IR_DOOR_X_MAX_TARGET = 16,
    LN_IR_DOOR_Y_MIN_TARGET = 17,
    LN_IR_DOOR_Y_MAX_TARGET = 18,
    LN_IR_CONE_TARGET = 19,
    LN_IR_COUNT = 20
};
#define LN_IR_POS(motor) ((uint16_t)(LN_IR_DOOR_X_MIN_POS + (motor)))
#define LN_IR_TARGET(motor) ((uint16_t)(LN_IR_DOOR_X_MIN_TARGET + (motor)))

/* Bit numbers of input register `status`. */
enum ln_status_bit {
    LN_STATUS_MOVING = 0,
    LN_STATUS_FADING = 1,
    LN_STATUS_HOMED = 2,
    LN_STATUS_WATCHDOG_TRIPPED = 3,
    LN_STATUS_FAULT = 4
};

/* Bit numbers of input register `faults` (latched; cleared by control bit1). */
enum ln_fault_bit {
    LN_FAULT_STALL_DOOR_X_MIN = 0,
    LN_FAULT_STALL_DOOR_X_MAX = 1,
    LN_FAULT_STALL_DOOR_Y_MIN = 2,
    LN_FAULT_STALL_DOOR_Y_MAX = 3,
    LN_FAULT_STALL_CONE = 4,
    LN_FAULT_EEPROM_CORRUPT = 5,
    LN_FAULT_SETPOINT_CLAMPED = 6
};

/* Bits of holding register `control`. */
enum ln_control_bit {
    LN_CONTROL_HOME = 1u << 0,
    LN_CONTROL_CLEAR_FAULTS = 1u << 1,
    LN_CONTROL_SAVE = 1u << 2,
    LN_CONTROL_STOP = 1u << 3
};

typedef enum { LN_U16 = 0, LN_S16 = 1 } ln_reg_type_t;

/* One register. For input registers def/min/max are unused (0). */
typedef struct ln_reg_desc {
    const char *name;
    uint16_t address;
    ln_reg_type_t type;
    int32_t def;
    int32_t min;
    int32_t max;
} ln_reg_desc_t;

extern const ln_reg_desc_t ln_holding_regs[LN_HR_COUNT];
extern const ln_reg_desc_t ln_input_regs[LN_IR_COUNT];

/* Names for the dump/check tool and logs. */
extern const char *const ln_motor_names[LN_MOTOR_COUNT];
extern const char *const ln_status_bit_names[5];
extern const char *const ln_fault_bit_names[7];

/* Interpret a register value as signed 16-bit (portable, no
 * implementation-defined conversion). */
static inline int32_t ln_reg_s16(uint16_t raw)
{
    return raw >= 0x8000u ? (int32_t)raw - 65536 : (int32_t)raw;
}

/* Value as it travels: two's-complement u16 of a value in -32768..65535. */
static inline uint16_t ln_reg_raw(int32_t value)
{
    return (uint16_t)((uint32_t)value & 0xFFFFu);
}

/* Is `raw` an acceptable value for holding register `addr`? (range check
 * from the table; signed registers compared as signed). */
int ln_holding_value_ok(uint16_t addr, uint16_t raw);

#endif
