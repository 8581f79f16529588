#include "lampnode/regmap.h"

#define S16_MIN (-32768)
#define S16_MAX 32767

const ln_reg_desc_t ln_holding_regs[LN_HR_COUNT] = {
    {"level_sp", 0, LN_U16, 0, 0, 65535},
    {"door_x_min_sp", 1, LN_S16, -9000, S16_MIN, S16_MAX},
    {"door_x_max_sp", 2, LN_S16, 9000, S16_MIN, S16_MAX},
    {"door_y_min_sp", 3, LN_S16, -9000, S16_MIN, S16_MAX},
    {"door_y_max_sp", 4, LN_S16, 9000, S16_MIN, S16_MAX},
    {"cone_sp", 5, LN_S16, 3000, S16_MIN, S16_MAX},
    {"fade_ms", 6, LN_U16, 0, 0, 65535},
    {"motor_speed", 7, LN_U16, 4000, 1, 65535},
    {"motor_accel", 8, LN_U16, 20000, 1, 65535},
    {"commit", 9, LN_U16, 0, 1, 65535},
    {"watchdog_ms", 10, LN_U16, 0, 0, 65535},
    {"safe_level", 11, LN_U16, 0, 0, 65535},
    {"control", 12, LN_U16, 0, 0, 15},
    {"unit_id", 13, LN_U16, 1, 1, 247},
    {"baud_code", 14, LN_U16, 4, 0, 5},
    {"reserved_15", 15, LN_U16, 0, 0, 0},
    {"door_x_min_lo", 16, LN_S16, -9000, S16_MIN, S16_MAX},
    {"door_x_min_hi", 17, LN_S16, 9000, S16_MIN, S16_MAX},
    {"door_x_max_lo", 18, LN_S16, -9000, S16_MIN, S16_MAX},
    {"door_x_max_hi", 19, LN_S16, 9000, S16_MIN, S16_MAX},
    {"door_y_min_lo", 20, LN_S16, -9000, S16_MIN, S16_MAX},
    {"door_y_min_hi", 21, LN_S16, 9000, S16_MIN, S16_MAX},
    {"door_y_max_lo", 22, LN_S16, -9000, S16_MIN, S16_MAX},
    {"door_y_max_hi", 23, LN_S16, 9000, S16_MIN, S16_MAX},
    {"cone_lo", 24, LN_S16, 0, S16_MIN, S16_MAX},
    {"cone_hi", 25, LN_S16, 6000, S16_MIN, S16_MAX},
};

const ln_reg_desc_t ln_input_regs[LN_IR_COUNT] = {
    {"device_id", 0, LN_U16, 0, 0, 0},
    {"fw_version", 1, LN_U16, 0, 0, 0},
    {"regmap_version", 2, LN_U16, 0, 0, 0},
    {"serial_hi", 3, LN_U16, 0, 0, 0},
    {"serial_lo", 4, LN_U16, 0, 0, 0},
    {"status", 5, LN_U16, 0, 0, 0},
    {"faults", 6, LN_U16, 0, 0, 0},
    {"level_out", 7, LN_U16, 0, 0, 0},
    {"door_x_min_pos", 8, LN_S16, 0, 0, 0},
    {"door_x_max_pos", 9, LN_S16, 0, 0, 0},
    {"door_y_min_pos", 10, LN_S16, 0, 0, 0},
    {"door_y_max_pos", 11, LN_S16, 0, 0, 0},
    {"cone_pos", 12, LN_S16, 0, 0, 0},
    {"commit_seq", 13, LN_U16, 0, 0, 0},
    {"level_target", 14, LN_U16, 0, 0, 0},
    {"door_x_min_target", 15, LN_S16, 0, 0, 0},
    {"door_x_max_target", 16, LN_S16, 0, 0, 0},
    {"door_y_min_target", 17, LN_S16, 0, 0, 0},
    {"door_y_max_target", 18, LN_S16, 0, 0, 0},
    {"cone_target", 19, LN_S16, 0, 0, 0},
};

const char *const ln_motor_names[LN_MOTOR_COUNT] = {
    "door_x_min", "door_x_max", "door_y_min", "door_y_max", "cone",
};

const char *const ln_status_bit_names[5] = {
    "moving", "fading", "homed", "watchdog_tripped", "fault",
};

const char *const ln_fault_bit_names[7] = {
    "stall_door_x_min", "stall_door_x_max", "stall_door_y_min", "stall_door_y_max",
    "stall_cone",       "eeprom_corrupt",   "setpoint_clamped",
};

int ln_holding_value_ok(uint16_t addr, uint16_t raw)
{
    if (addr >= LN_HR_COUNT) {
        return 0;
    }
    const ln_reg_desc_t *d = &ln_holding_regs[addr];
    int32_t v = d->type == LN_S16 ? ln_reg_s16(raw) : (int32_t)raw;
    return v >= d->min && v <= d->max;
}
