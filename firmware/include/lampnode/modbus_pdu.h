/* Modbus application layer: one request PDU in, one response PDU out.
 *
 * Function codes: 03 read holding, 04 read input, 06 write single,
 * 16 write multiple, 08 diagnostics sub-function 0 (return query data:
 * the request is echoed). Anything else answers exception 01.
 *
 * Checks, in the order the Modbus application protocol spec gives them:
 * function code (01), quantity and PDU shape (03), address range (02),
 * then the register handler's own verdict (03 value, 04 device failure).
 */
#ifndef LAMPNODE_MODBUS_PDU_H
#define LAMPNODE_MODBUS_PDU_H

#include <stdbool.h>
#include <stdint.h>

#include "lampnode/error.h"

#define LN_MB_READ_MAX 125u
#define LN_MB_WRITE_MAX 123u

typedef struct ln_mb_registers {
    uint16_t holding_count; /* addresses 0..holding_count-1 exist */
    uint16_t input_count;
    /* Read count registers starting at addr (range already checked). */
    ln_err_t (*read_holding)(void *ctx, uint16_t addr, uint16_t count, uint16_t *out);
    ln_err_t (*read_input)(void *ctx, uint16_t addr, uint16_t count, uint16_t *out);
    /* Write count registers (range checked). Must validate all values
     * before changing anything; return LN_ERR_ILLEGAL_VALUE to refuse the
     * whole request, LN_ERR_DEVICE_FAILURE if acting on it failed. */
    ln_err_t (*write_holding)(void *ctx, uint16_t addr, uint16_t count, const uint16_t *values);
    void *ctx;
} ln_mb_registers_t;

/* Handle request PDU req[0..req_len) (function code first, no unit id, no
 * CRC). Writes the response PDU to resp (room for LN_RTU_PDU_MAX bytes) and
 * returns its length. For a broadcast, writes are acted on, reads and
 * diagnostics are ignored, and the return value is always 0 (no reply). */
uint16_t ln_mb_handle(const ln_mb_registers_t *regs, const uint8_t *req, uint16_t req_len,
                      uint8_t *resp, bool broadcast);

#endif
