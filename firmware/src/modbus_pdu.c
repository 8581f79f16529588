#include "lampnode/modbus_pdu.h"

#include <string.h>

#include "lampnode/modbus_rtu.h"

static uint16_t get_u16(const uint8_t *p)
{
    return (uint16_t)(((uint16_t)p[0] << 8) | p[1]);
}

static void put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v >> 8);
    p[1] = (uint8_t)(v & 0xFFu);
}

static uint16_t exception(uint8_t *resp, uint8_t fc, ln_err_t code)
{
    resp[0] = (uint8_t)(fc | 0x80u);
    resp[1] = (uint8_t)code;
    return 2;
}

/* Map a handler result to a Modbus exception code. */
static ln_err_t as_exception(ln_err_t err)
{
    switch (err) {
    case LN_ERR_ILLEGAL_FUNCTION:
    case LN_ERR_ILLEGAL_ADDRESS:
    case LN_ERR_ILLEGAL_VALUE:
    case LN_ERR_DEVICE_FAILURE:
    case LN_ERR_BUSY:
        return err;
    default:
        return LN_ERR_DEVICE_FAILURE;
    }
}

static int range_ok(uint16_t addr, uint16_t count, uint16_t size)
{
    return (uint32_t)addr + (uint32_t)count <= (uint32_t)size;
}

static uint16_t read_regs(const ln_mb_registers_t *regs, const uint8_t *req, uint16_t req_len,
                          uint8_t *resp, int input)
{
    uint8_t fc = req[0];
    if (req_len != 5u) {
        return exception(resp, fc, LN_ERR_ILLEGAL_VALUE);
    }
    uint16_t addr = get_u16(req + 1);
    uint16_t count = get_u16(req + 3);
    if (count < 1u || count > LN_MB_READ_MAX) {
        return exception(resp, fc, LN_ERR_ILLEGAL_VALUE);
    }
    uint16_t size = input ? regs->input_count : regs->holding_count;
    if (!range_ok(addr, count, size)) {
        return exception(resp, fc, LN_ERR_ILLEGAL_ADDRESS);
    }
    uint16_t values[LN_MB_READ_MAX];
    ln_err_t err = input ? regs->read_input(regs->ctx, addr, count, values)
                         : regs->read_holding(regs->ctx, addr, count, values);
    if (err != LN_OK) {
        return exception(resp, fc, as_exception(err));
    }
    resp[0] = fc;
    resp[1] = (uint8_t)(count * 2u);
    for (uint16_t i = 0; i < count; i++) {
        put_u16(resp + 2 + 2 * i, values[i]);
    }
    return (uint16_t)(2u + count * 2u);
}

static uint16_t write_single(const ln_mb_registers_t *regs, const uint8_t *req, uint16_t req_len,
                             uint8_t *resp)
{
    uint8_t fc = req[0];
    if (req_len != 5u) {
        return exception(resp, fc, LN_ERR_ILLEGAL_VALUE);
    }
    uint16_t addr = get_u16(req + 1);
    uint16_t value = get_u16(req + 3);
    if (!range_ok(addr, 1, regs->holding_count)) {
        return exception(resp, fc, LN_ERR_ILLEGAL_ADDRESS);
    }
    ln_err_t err = regs->write_holding(regs->ctx, addr, 1, &value);
    if (err != LN_OK) {
        return exception(resp, fc, as_exception(err));
    }
    memcpy(resp, req, 5);
    return 5;
}

static uint16_t write_multiple(const ln_mb_registers_t *regs, const uint8_t *req,
                               uint16_t req_len, uint8_t *resp)
{
    uint8_t fc = req[0];
    if (req_len < 6u) {
        return exception(resp, fc, LN_ERR_ILLEGAL_VALUE);
    }
    uint16_t addr = get_u16(req + 1);
    uint16_t count = get_u16(req + 3);
    uint8_t bytes = req[5];
    if (count < 1u || count > LN_MB_WRITE_MAX || bytes != count * 2u ||
        req_len != 6u + (uint16_t)bytes) {
        return exception(resp, fc, LN_ERR_ILLEGAL_VALUE);
    }
    if (!range_ok(addr, count, regs->holding_count)) {
        return exception(resp, fc, LN_ERR_ILLEGAL_ADDRESS);
    }
    uint16_t values[LN_MB_WRITE_MAX];
    for (uint16_t i = 0; i < count; i++) {
        values[i] = get_u16(req + 6 + 2 * i);
    }
    ln_err_t err = regs->write_holding(regs->ctx, addr, count, values);
    if (err != LN_OK) {
        return exception(resp, fc, as_exception(err));
    }
    resp[0] = fc;
    put_u16(resp + 1, addr);
    put_u16(resp + 3, count);
    return 5;
}

static uint16_t diagnostics(const uint8_t *req, uint16_t req_len, uint8_t *resp)
{
    uint8_t fc = req[0];
    if (req_len < 3u) {
        return exception(resp, fc, LN_ERR_ILLEGAL_VALUE);
    }
    if (get_u16(req + 1) != 0u) {
        return exception(resp, fc, LN_ERR_ILLEGAL_FUNCTION); /* sub-function unsupported */
    }
    memcpy(resp, req, req_len); /* return query data: echo */
    return req_len;
}

uint16_t ln_mb_handle(const ln_mb_registers_t *regs, const uint8_t *req, uint16_t req_len,
                      uint8_t *resp, bool broadcast)
{
    if (req_len < 1u || req_len > LN_RTU_PDU_MAX) {
        return 0;
    }
    uint8_t fc = req[0];
    uint16_t n;
    switch (fc) {
    case 0x03:
    case 0x04:
        if (broadcast) {
            return 0; /* reads make no sense broadcast: ignored */
        }
        return read_regs(regs, req, req_len, resp, fc == 0x04);
    case 0x06:
        n = write_single(regs, req, req_len, resp);
        break;
    case 0x10:
        n = write_multiple(regs, req, req_len, resp);
        break;
    case 0x08:
        if (broadcast) {
            return 0;
        }
        return diagnostics(req, req_len, resp);
    default:
        if (fc & 0x80u) {
            return 0; /* an exception response on the bus, not a request */
        }
        n = exception(resp, fc, LN_ERR_ILLEGAL_FUNCTION);
        break;
    }
    return broadcast ? 0 : n;
}
