#include "lampnode/node.h"

#include <string.h>

static uint32_t now_us(const ln_node_t *n)
{
    const ln_platform_t *p = n->plat;
    if (p->micros != NULL) {
        return p->micros(p->ctx);
    }
    return p->millis(p->ctx) * 1000u;
}

static uint32_t t35_for(const ln_node_t *n, uint32_t baud)
{
    uint32_t t = ln_rtu_t35_us(baud);
    return n->plat->micros != NULL ? t : t + 1000u;
}

static int32_t hr_s16(const ln_node_t *n, uint16_t addr)
{
    return ln_reg_s16(n->hr[addr]);
}

static void set_fault(ln_node_t *n, unsigned bit)
{
    n->faults = (uint16_t)(n->faults | (1u << bit));
}

/* ---- motors ---------------------------------------------------------- */

static void start_homing(ln_node_t *n, int m)
{
    ln_motor_t *mo = &n->motors[m];
    int32_t lo = hr_s16(n, LN_HR_LO(m));
    int32_t hi = hr_s16(n, LN_HR_HI(m));
    int32_t span = hi > lo ? hi - lo : lo - hi;
    mo->homed = 0;
    mo->lag_ms = 0;
    mo->state = LN_MOTOR_HOMING;
    mo->home_goal = ln_motor_cmd_steps(mo) - span - LN_HOME_OVERTRAVEL;
}

static void stop_motor(ln_node_t *n, int m)
{
    ln_motor_t *mo = &n->motors[m];
    if (mo->state == LN_MOTOR_STALLED) {
        return;
    }
    mo->target = ln_motor_stop_point(mo, n->hr[LN_HR_MOTOR_ACCEL]);
    mo->state = LN_MOTOR_IDLE; /* a stopped homing run leaves homed = 0 */
}

static void tick_motor(ln_node_t *n, int m)
{
    const ln_platform_t *p = n->plat;
    ln_motor_t *mo = &n->motors[m];
    uint32_t vmax = n->hr[LN_HR_MOTOR_SPEED];
    uint32_t accel = n->hr[LN_HR_MOTOR_ACCEL];
    uint8_t id = (uint8_t)m;

    if (mo->state == LN_MOTOR_HOMING) {
        if (p->home_switch != NULL && p->home_switch(p->ctx, id)) {
            int32_t lo = hr_s16(n, LN_HR_LO(m));
            int32_t hi = hr_s16(n, LN_HR_HI(m));
            int32_t home = lo < hi ? lo : hi;
            int32_t raw = p->motor_position(p->ctx, id);
            mo->offset = raw - home;
            mo->pos_u = (int64_t)home * LN_USTEPS_PER_STEP;
            mo->vel_m = 0;
            mo->measured = home;
            mo->state = LN_MOTOR_IDLE;
            mo->homed = 1;
            p->motor_command(p->ctx, id, raw);
            return;
        }
        uint32_t hs = vmax < LN_HOME_SPEED_MAX ? vmax : LN_HOME_SPEED_MAX;
        int64_t goal = (int64_t)mo->home_goal * LN_USTEPS_PER_STEP;
        ln_motion_step(mo, goal, hs, accel);
        if (mo->pos_u == goal && mo->vel_m == 0) {
            /* Travelled the whole span and more without finding the switch. */
            mo->state = LN_MOTOR_STALLED;
            set_fault(n, LN_FAULT_STALL_DOOR_X_MIN + (unsigned)m);
        }
    } else if (mo->state == LN_MOTOR_IDLE) {
        ln_motion_step(mo, (int64_t)mo->target * LN_USTEPS_PER_STEP, vmax, accel);
    }
    if (mo->state != LN_MOTOR_STALLED) {
        p->motor_command(p->ctx, id, ln_motor_cmd_steps(mo) + mo->offset);
    }
    int32_t measured = p->motor_position(p->ctx, id) - mo->offset;
    if (ln_motor_check_stall(mo, measured, ln_stall_allowance(vmax))) {
        set_fault(n, LN_FAULT_STALL_DOOR_X_MIN + (unsigned)m);
    }
}

/* ---- settings -------------------------------------------------------- */

static void apply_settings(ln_node_t *n, const ln_settings_t *s)
{
    n->hr[LN_HR_UNIT_ID] = s->unit_id;
    n->hr[LN_HR_BAUD_CODE] = s->baud_code;
    n->hr[LN_HR_MOTOR_SPEED] = s->motor_speed;
    n->hr[LN_HR_MOTOR_ACCEL] = s->motor_accel;
    n->hr[LN_HR_WATCHDOG_MS] = s->watchdog_ms;
    n->hr[LN_HR_SAFE_LEVEL] = s->safe_level;
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        n->hr[LN_HR_LO(m)] = ln_reg_raw(s->lo[m]);
        n->hr[LN_HR_HI(m)] = ln_reg_raw(s->hi[m]);
    }
}

static void settings_from_registers(const ln_node_t *n, ln_settings_t *s)
{
    s->unit_id = n->hr[LN_HR_UNIT_ID];
    s->baud_code = n->hr[LN_HR_BAUD_CODE];
    s->motor_speed = n->hr[LN_HR_MOTOR_SPEED];
    s->motor_accel = n->hr[LN_HR_MOTOR_ACCEL];
    s->watchdog_ms = n->hr[LN_HR_WATCHDOG_MS];
    s->safe_level = n->hr[LN_HR_SAFE_LEVEL];
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        s->lo[m] = (int16_t)hr_s16(n, LN_HR_LO(m));
        s->hi[m] = (int16_t)hr_s16(n, LN_HR_HI(m));
    }
}

static ln_err_t save_settings(ln_node_t *n)
{
    const ln_platform_t *p = n->plat;
    ln_settings_t s;
    uint8_t image[LN_EEPROM_IMAGE_SIZE];
    uint8_t check[LN_EEPROM_IMAGE_SIZE];
    settings_from_registers(n, &s);
    ln_settings_encode(&s, image);
    if (p->eeprom_write(p->ctx, 0, image, LN_EEPROM_IMAGE_SIZE) != LN_OK ||
        p->eeprom_read(p->ctx, 0, check, LN_EEPROM_IMAGE_SIZE) != LN_OK ||
        memcmp(image, check, LN_EEPROM_IMAGE_SIZE) != 0) {
        return LN_ERR_DEVICE_FAILURE;
    }
    return LN_OK;
}

/* ---- commands -------------------------------------------------------- */

static void commit(ln_node_t *n, uint16_t seq)
{
    bool clamped = false;
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        n->motors[m].target = ln_clamp_limits(hr_s16(n, LN_HR_SP(m)), hr_s16(n, LN_HR_LO(m)),
                                              hr_s16(n, LN_HR_HI(m)), &clamped);
    }
    if (clamped) {
        set_fault(n, LN_FAULT_SETPOINT_CLAMPED);
    }
    ln_dimmer_fade_to(&n->dimmer, n->hr[LN_HR_LEVEL_SP], n->hr[LN_HR_FADE_MS]);
    n->commit_seq = seq;
    ln_watchdog_reset(&n->watchdog);
}

static ln_err_t control(ln_node_t *n, uint16_t bits)
{
    if (bits & LN_CONTROL_CLEAR_FAULTS) {
        n->faults = 0;
        for (int m = 0; m < LN_MOTOR_COUNT; m++) {
            ln_motor_t *mo = &n->motors[m];
            if (mo->state == LN_MOTOR_STALLED) {
                /* Resume from where it really is: towards its target if
                 * homed, else homing again. */
                mo->state = LN_MOTOR_IDLE;
                mo->pos_u = (int64_t)mo->measured * LN_USTEPS_PER_STEP;
                mo->vel_m = 0;
                mo->lag_ms = 0;
                if (!mo->homed && n->plat->home_switch != NULL) {
                    start_homing(n, m);
                }
            }
        }
    }
    if (bits & LN_CONTROL_STOP) {
        for (int m = 0; m < LN_MOTOR_COUNT; m++) {
            stop_motor(n, m);
        }
    }
    if (bits & LN_CONTROL_HOME) {
        for (int m = 0; m < LN_MOTOR_COUNT; m++) {
            if (n->motors[m].state != LN_MOTOR_STALLED) {
                start_homing(n, m);
            }
        }
    }
    if (bits & LN_CONTROL_SAVE) {
        return save_settings(n);
    }
    return LN_OK;
}

static void watchdog_trip(ln_node_t *n)
{
    ln_dimmer_fade_to(&n->dimmer, n->hr[LN_HR_SAFE_LEVEL], n->hr[LN_HR_FADE_MS]);
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        stop_motor(n, m);
    }
}

/* ---- register access ------------------------------------------------- */

static uint16_t status_bits(const ln_node_t *n)
{
    unsigned s = 0;
    unsigned homed = 1;
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        if (ln_motor_busy(&n->motors[m])) {
            s |= 1u << LN_STATUS_MOVING;
        }
        homed &= n->motors[m].homed;
    }
    if (ln_dimmer_fading(&n->dimmer)) {
        s |= 1u << LN_STATUS_FADING;
    }
    if (homed) {
        s |= 1u << LN_STATUS_HOMED;
    }
    if (n->watchdog.tripped) {
        s |= 1u << LN_STATUS_WATCHDOG_TRIPPED;
    }
    if (n->faults != 0u) {
        s |= 1u << LN_STATUS_FAULT;
    }
    return (uint16_t)s;
}

static uint16_t s16_sat(int32_t v)
{
    if (v < -32768) {
        v = -32768;
    } else if (v > 32767) {
        v = 32767;
    }
    return ln_reg_raw(v);
}

uint16_t ln_node_input(ln_node_t *n, uint16_t addr)
{
    if (addr >= LN_IR_DOOR_X_MIN_POS && addr < LN_IR_DOOR_X_MIN_POS + LN_MOTOR_COUNT) {
        return s16_sat(n->motors[addr - LN_IR_DOOR_X_MIN_POS].measured);
    }
    if (addr >= LN_IR_DOOR_X_MIN_TARGET && addr < LN_IR_DOOR_X_MIN_TARGET + LN_MOTOR_COUNT) {
        return s16_sat(n->motors[addr - LN_IR_DOOR_X_MIN_TARGET].target);
    }
    switch (addr) {
    case LN_IR_DEVICE_ID: return LN_DEVICE_ID;
    case LN_IR_FW_VERSION: return LN_FW_VERSION;
    case LN_IR_REGMAP_VERSION: return LN_REGMAP_VERSION;
    case LN_IR_SERIAL_HI: return (uint16_t)(n->serial >> 16);
    case LN_IR_SERIAL_LO: return (uint16_t)(n->serial & 0xFFFFu);
    case LN_IR_STATUS: return status_bits(n);
    case LN_IR_FAULTS: return n->faults;
    case LN_IR_LEVEL_OUT: return n->dimmer.level;
    case LN_IR_COMMIT_SEQ: return n->commit_seq;
    case LN_IR_LEVEL_TARGET: return n->dimmer.target;
    default: return 0;
    }
}

ln_err_t ln_node_read_holding(ln_node_t *n, uint16_t addr, uint16_t count, uint16_t *out)
{
    if ((uint32_t)addr + count > LN_HR_COUNT) {
        return LN_ERR_ILLEGAL_ADDRESS;
    }
    memcpy(out, &n->hr[addr], (size_t)count * sizeof(uint16_t));
    return LN_OK;
}

ln_err_t ln_node_read_input(ln_node_t *n, uint16_t addr, uint16_t count, uint16_t *out)
{
    if ((uint32_t)addr + count > LN_IR_COUNT) {
        return LN_ERR_ILLEGAL_ADDRESS;
    }
    for (uint16_t i = 0; i < count; i++) {
        out[i] = ln_node_input(n, (uint16_t)(addr + i));
    }
    return LN_OK;
}

/* Register a as it would read after writing values[0..count) from addr. */
static int32_t s16_after(const ln_node_t *n, uint16_t a, uint16_t addr, uint16_t count,
                         const uint16_t *values)
{
    uint16_t raw = (a >= addr && a - addr < count) ? values[a - addr] : n->hr[a];
    return ln_reg_s16(raw);
}

/* Would every motor still have lo <= hi after this write? (Inverted limits are
 * refused, exception 03, rather than guessed at.) */
static int limits_stay_ordered(const ln_node_t *n, uint16_t addr, uint16_t count,
                               const uint16_t *values)
{
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        if (s16_after(n, LN_HR_LO(m), addr, count, values) >
            s16_after(n, LN_HR_HI(m), addr, count, values)) {
            return 0;
        }
    }
    return 1;
}

ln_err_t ln_node_write_holding(ln_node_t *n, uint16_t addr, uint16_t count,
                               const uint16_t *values)
{
    if ((uint32_t)addr + count > LN_HR_COUNT) {
        return LN_ERR_ILLEGAL_ADDRESS;
    }
    /* All or nothing: check every value before acting on any. */
    for (uint16_t i = 0; i < count; i++) {
        if (!ln_holding_value_ok((uint16_t)(addr + i), values[i])) {
            return LN_ERR_ILLEGAL_VALUE;
        }
    }
    if (!limits_stay_ordered(n, addr, count, values)) {
        return LN_ERR_ILLEGAL_VALUE;
    }
    ln_err_t result = LN_OK;
    for (uint16_t i = 0; i < count; i++) {
        uint16_t a = (uint16_t)(addr + i);
        if (a == LN_HR_CONTROL) {
            ln_err_t err = control(n, values[i]); /* acted on, reads back 0 */
            if (err != LN_OK) {
                result = err;
            }
            continue;
        }
        n->hr[a] = values[i];
        if (a == LN_HR_COMMIT) {
            commit(n, values[i]);
        }
    }
    return result;
}

/* ---- Modbus glue ----------------------------------------------------- */

static ln_err_t rd_holding(void *ctx, uint16_t addr, uint16_t count, uint16_t *out)
{
    return ln_node_read_holding(ctx, addr, count, out);
}

static ln_err_t rd_input(void *ctx, uint16_t addr, uint16_t count, uint16_t *out)
{
    return ln_node_read_input(ctx, addr, count, out);
}

static ln_err_t wr_holding(void *ctx, uint16_t addr, uint16_t count, const uint16_t *values)
{
    return ln_node_write_holding(ctx, addr, count, values);
}

static void on_frame(void *ctx, const uint8_t *adu, uint16_t len)
{
    ln_node_t *n = ctx;
    const ln_platform_t *p = n->plat;
    uint8_t unit = adu[0];
    if (unit != 0u && unit != n->unit_id) {
        return; /* another node's traffic: silence */
    }
    if (p->accept_request != NULL && !p->accept_request(p->ctx, adu, len)) {
        return;
    }
    ln_watchdog_feed(&n->watchdog);
    uint8_t resp[LN_RTU_ADU_MAX];
    uint16_t plen = ln_mb_handle(&n->regs, adu + 1, (uint16_t)(len - 3u), resp + 1, unit == 0u);
    if (plen == 0u) {
        return;
    }
    resp[0] = unit;
    uint16_t total = ln_rtu_seal(resp, (uint16_t)(plen + 1u));
    if (p->uart_write(p->ctx, resp, total) != LN_OK) {
        n->tx_errors++;
    }
}

/* ---- life cycle ------------------------------------------------------ */

ln_err_t ln_node_init(ln_node_t *n, const ln_platform_t *p, uint32_t serial)
{
    if (n == NULL || p == NULL || p->uart_write == NULL || p->millis == NULL ||
        p->set_level == NULL || p->motor_command == NULL || p->motor_position == NULL ||
        p->eeprom_read == NULL || p->eeprom_write == NULL) {
        return LN_ERR_INVALID_ARG;
    }
    memset(n, 0, sizeof(*n));
    n->plat = p;
    n->serial = serial;
    for (uint16_t a = 0; a < LN_HR_COUNT; a++) {
        n->hr[a] = ln_reg_raw(ln_holding_regs[a].def);
    }

    ln_settings_t s;
    uint8_t image[LN_EEPROM_IMAGE_SIZE];
    ln_err_t err = p->eeprom_read(p->ctx, 0, image, LN_EEPROM_IMAGE_SIZE);
    if (err != LN_OK) {
        ln_settings_defaults(&s);
        set_fault(n, LN_FAULT_EEPROM_CORRUPT);
    } else if (ln_settings_decode(image, &s) == LN_ERR_EEPROM_CORRUPT) {
        set_fault(n, LN_FAULT_EEPROM_CORRUPT);
    }
    apply_settings(n, &s);
    n->unit_id = (uint8_t)n->hr[LN_HR_UNIT_ID];
    n->baud = ln_baud_of_code(n->hr[LN_HR_BAUD_CODE]);

    n->regs.holding_count = LN_HR_COUNT;
    n->regs.input_count = LN_IR_COUNT;
    n->regs.read_holding = rd_holding;
    n->regs.read_input = rd_input;
    n->regs.write_holding = wr_holding;
    n->regs.ctx = n;
    ln_rtu_init(&n->rtu, t35_for(n, n->baud), on_frame, n);

    ln_dimmer_init(&n->dimmer, 0);
    n->duty = 0;
    p->set_level(p->ctx, 0);
    ln_watchdog_init(&n->watchdog);

    bool ignored = false;
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        ln_motor_t *mo = &n->motors[m];
        ln_motor_init(mo, p->motor_position(p->ctx, (uint8_t)m));
        mo->target = ln_clamp_limits(hr_s16(n, LN_HR_SP(m)), hr_s16(n, LN_HR_LO(m)),
                                     hr_s16(n, LN_HR_HI(m)), &ignored);
        if (p->home_switch != NULL) {
            start_homing(n, m);
        } else {
            mo->homed = 1;
        }
    }
    n->last_ms = p->millis(p->ctx);
    return LN_OK;
}

ln_err_t ln_node_set_unit_id(ln_node_t *n, uint8_t unit_id)
{
    if (unit_id < 1u || unit_id > 247u) {
        return LN_ERR_INVALID_ARG;
    }
    n->unit_id = unit_id;
    n->hr[LN_HR_UNIT_ID] = unit_id;
    return LN_OK;
}

ln_err_t ln_node_set_baud(ln_node_t *n, uint32_t baud)
{
    if (baud == 0u) {
        return LN_ERR_INVALID_ARG;
    }
    n->baud = baud;
    n->rtu.t35_us = t35_for(n, baud);
    return LN_OK;
}

void ln_node_rx_at(ln_node_t *n, const uint8_t *data, size_t len, uint32_t t_us)
{
    ln_rtu_feed(&n->rtu, data, len, t_us);
}

void ln_node_rx(ln_node_t *n, const uint8_t *data, size_t len)
{
    ln_rtu_feed(&n->rtu, data, len, now_us(n));
}

void ln_node_tick(ln_node_t *n)
{
    const ln_platform_t *p = n->plat;
    n->ticks++;
    if (ln_watchdog_tick(&n->watchdog, n->hr[LN_HR_WATCHDOG_MS])) {
        watchdog_trip(n);
    }
    ln_dimmer_tick(&n->dimmer);
    uint16_t duty = ln_dimmer_curve(n->dimmer.level);
    if (duty != n->duty) {
        n->duty = duty;
        p->set_level(p->ctx, duty);
    }
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        tick_motor(n, m);
    }
}

void ln_node_poll(ln_node_t *n)
{
    const ln_platform_t *p = n->plat;
    ln_rtu_poll(&n->rtu, now_us(n));
    uint32_t now = p->millis(p->ctx);
    uint32_t due = now - n->last_ms;
    if (due > LN_NODE_MAX_CATCHUP_MS) {
        due = LN_NODE_MAX_CATCHUP_MS;
    }
    for (uint32_t i = 0; i < due; i++) {
        ln_node_tick(n);
    }
    n->last_ms = now;
}
