#include "fake_platform.h"

#include <string.h>

#include "lampnode/crc16.h"

static ln_err_t f_uart_write(void *ctx, const uint8_t *data, uint16_t len)
{
    fake_platform_t *f = ctx;
    if (f->tx_len + len > FAKE_TX_MAX) {
        return LN_ERR_IO;
    }
    memcpy(f->tx + f->tx_len, data, len);
    f->tx_len += len;
    f->tx_frames++;
    return LN_OK;
}

static uint32_t f_millis(void *ctx)
{
    const fake_platform_t *f = ctx;
    return f->now_us / 1000u;
}

static uint32_t f_micros(void *ctx)
{
    const fake_platform_t *f = ctx;
    return f->now_us;
}

static void f_set_level(void *ctx, uint16_t duty)
{
    fake_platform_t *f = ctx;
    f->duty = duty;
    f->level_calls++;
}

static void f_motor_command(void *ctx, uint8_t motor, int32_t raw)
{
    fake_platform_t *f = ctx;
    if (motor >= LN_MOTOR_COUNT) {
        return;
    }
    int32_t step = raw - f->raw_pos[motor];
    if (step < 0) {
        step = -step;
    }
    if (!f->stalled[motor]) {
        if (step > f->max_step[motor]) {
            f->max_step[motor] = step;
        }
        f->raw_pos[motor] = raw;
    }
}

static int32_t f_motor_position(void *ctx, uint8_t motor)
{
    const fake_platform_t *f = ctx;
    return motor < LN_MOTOR_COUNT ? f->raw_pos[motor] : 0;
}

static bool f_home_switch(void *ctx, uint8_t motor)
{
    const fake_platform_t *f = ctx;
    return motor < LN_MOTOR_COUNT && f->raw_pos[motor] <= 0;
}

static ln_err_t f_eeprom_read(void *ctx, uint16_t addr, uint8_t *data, uint16_t len)
{
    const fake_platform_t *f = ctx;
    if (f->eeprom_read_fails || (size_t)addr + len > FAKE_EEPROM_SIZE) {
        return LN_ERR_IO;
    }
    memcpy(data, f->eeprom + addr, len);
    return LN_OK;
}

static ln_err_t f_eeprom_write(void *ctx, uint16_t addr, const uint8_t *data, uint16_t len)
{
    fake_platform_t *f = ctx;
    if (f->eeprom_write_fails || (size_t)addr + len > FAKE_EEPROM_SIZE) {
        return LN_ERR_IO;
    }
    memcpy(f->eeprom + addr, data, len);
    return LN_OK;
}

static bool f_accept(void *ctx, const uint8_t *adu, uint16_t len)
{
    fake_platform_t *f = ctx;
    (void)adu;
    (void)len;
    f->requests++;
    return f->drop_every == 0u || f->requests % f->drop_every != 0u;
}

void fake_init(fake_platform_t *f, bool with_switches)
{
    memset(f, 0, sizeof(*f));
    memset(f->eeprom, 0xFF, sizeof(f->eeprom));
    f->now_us = 1000000u;
    f->plat.ctx = f;
    f->plat.uart_write = f_uart_write;
    f->plat.millis = f_millis;
    f->plat.micros = f_micros;
    f->plat.set_level = f_set_level;
    f->plat.motor_command = f_motor_command;
    f->plat.motor_position = f_motor_position;
    f->plat.home_switch = with_switches ? f_home_switch : NULL;
    f->plat.eeprom_read = f_eeprom_read;
    f->plat.eeprom_write = f_eeprom_write;
    f->plat.accept_request = f_accept;
}

void fake_run_ms(fake_platform_t *f, ln_node_t *node, uint32_t ms)
{
    for (uint32_t i = 0; i < ms; i++) {
        f->now_us += 1000u;
        ln_node_poll(node);
    }
}

size_t fake_adu(uint8_t unit, const uint8_t *pdu, size_t pdu_len, uint8_t *out)
{
    out[0] = unit;
    memcpy(out + 1, pdu, pdu_len);
    uint16_t crc = ln_crc16(out, pdu_len + 1u);
    out[pdu_len + 1u] = (uint8_t)(crc & 0xFFu);
    out[pdu_len + 2u] = (uint8_t)(crc >> 8);
    return pdu_len + 3u;
}

size_t fake_request(fake_platform_t *f, ln_node_t *node, uint8_t unit, const uint8_t *pdu,
                    size_t pdu_len, uint8_t *resp)
{
    uint8_t adu[LN_RTU_ADU_MAX + 8];
    size_t n = fake_adu(unit, pdu, pdu_len, adu);
    f->tx_len = 0;
    f->tx_frames = 0;
    f->now_us += 5000u; /* a silence before the request */
    ln_node_poll(node);
    ln_node_rx(node, adu, n);
    f->now_us += 5000u; /* and after it: frames by silence complete too */
    ln_node_poll(node);
    memcpy(resp, f->tx, f->tx_len);
    size_t got = f->tx_len;
    f->tx_len = 0;
    return got;
}

uint16_t fake_read_input(fake_platform_t *f, ln_node_t *node, uint16_t addr)
{
    uint8_t pdu[5] = {0x04, (uint8_t)(addr >> 8), (uint8_t)addr, 0, 1};
    uint8_t resp[FAKE_TX_MAX];
    size_t n = fake_request(f, node, node->unit_id, pdu, sizeof pdu, resp);
    if (n != 7u || resp[1] != 0x04) {
        return 0xDEADu;
    }
    return (uint16_t)((resp[3] << 8) | resp[4]);
}

uint16_t fake_read_holding(fake_platform_t *f, ln_node_t *node, uint16_t addr)
{
    uint8_t pdu[5] = {0x03, (uint8_t)(addr >> 8), (uint8_t)addr, 0, 1};
    uint8_t resp[FAKE_TX_MAX];
    size_t n = fake_request(f, node, node->unit_id, pdu, sizeof pdu, resp);
    if (n != 7u || resp[1] != 0x03) {
        return 0xDEADu;
    }
    return (uint16_t)((resp[3] << 8) | resp[4]);
}

int fake_write(fake_platform_t *f, ln_node_t *node, uint16_t addr, uint16_t value)
{
    uint8_t pdu[5] = {0x06, (uint8_t)(addr >> 8), (uint8_t)addr, (uint8_t)(value >> 8),
                      (uint8_t)value};
    uint8_t resp[FAKE_TX_MAX];
    size_t n = fake_request(f, node, node->unit_id, pdu, sizeof pdu, resp);
    if (n == 5u && resp[1] == 0x86u) {
        return resp[2];
    }
    if (n != 8u) {
        return -1;
    }
    return 0;
}
