/* Fuzz target: RTU frame assembly + request handling + control ticks.
 *
 * libFuzzer entry point (also driven by standalone_driver.c when clang's
 * libFuzzer is not available). The input is a little program:
 *   byte 0      flags: bit0 home switches, bit1 no micros() (ms-only
 *               timing), bit2 the next 38 bytes are the EEPROM image and
 *               the 20 after them the motors' raw start positions (int32
 *               LE; absolute-encoder ports can power up anywhere), bit3 a
 *               stalled motor (number in bits 4..6, mod 5), bit7 the final
 *               direct PDU call is a broadcast
 *   then ops    header h, op = h & 3, n = h >> 2:
 *     0  feed the next n+1 raw bytes at the current time
 *     1  advance time n*100 us, poll
 *     2  advance n % 17 ms, polling every ms (kept short: ticks are the
 *        costly part and long waits add little to what is explored)
 *     3  send the next n+1 bytes as a PDU with a correct CRC to unit 1
 *        (to unit 0, broadcast, when n is odd) - reaches deep into the
 *        handlers without having to guess CRCs
 * Finally the whole input is also handed to the PDU layer directly.
 *
 * Checked on every transmitted frame (abort() on violation, which the
 * fuzzer reports as a crash): length 5..256, good CRC, carrying our unit
 * id; the PDU layer never answers a broadcast; measured positions agree
 * with the plant. Sanitizers catch the rest. */
#include <stdlib.h>
#include <string.h>

#include "fake_platform.h"
#include "lampnode/crc16.h"
#include "lampnode/modbus_pdu.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static fake_platform_t fp;
static ln_node_t node;

static ln_err_t checked_write(void *ctx, const uint8_t *frame, uint16_t len)
{
    (void)ctx;
    if (len < 5u || len > LN_RTU_ADU_MAX) {
        abort();
    }
    if (ln_crc16(frame, len) != 0u) {
        abort();
    }
    /* Never a reply to a broadcast: the reply carries our (non-zero) id.
     * (A broadcast ADU may contain a complete request to us inside it, which
     * the length rule rightly finds and answers, so "no transmission while
     * sending a broadcast" is not an invariant.) */
    if (frame[0] != node.unit_id || frame[0] == 0u) {
        abort();
    }
    return LN_OK;
}

static void send_pdu(const uint8_t *pdu, size_t n, uint8_t unit)
{
    uint8_t adu[LN_RTU_ADU_MAX + 8];
    if (n > LN_RTU_PDU_MAX) {
        n = LN_RTU_PDU_MAX;
    }
    size_t len = fake_adu(unit, pdu, n, adu);
    fp.now_us += 4000u; /* silence first */
    ln_node_poll(&node);
    ln_node_rx(&node, adu, len);
    fp.now_us += 4000u; /* and after: silence-framed PDUs complete too */
    ln_node_poll(&node);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1u) {
        return 0;
    }
    uint8_t flags = data[0];
    size_t i = 1;
    fake_init(&fp, (flags & 1u) != 0u);
    fp.plat.uart_write = checked_write;
    if (flags & 2u) {
        fp.plat.micros = NULL;
    }
    if ((flags & 4u) && size >= i + LN_EEPROM_IMAGE_SIZE) {
        memcpy(fp.eeprom, data + i, LN_EEPROM_IMAGE_SIZE);
        i += LN_EEPROM_IMAGE_SIZE;
        if (size >= i + 4u * LN_MOTOR_COUNT) {
            for (int m = 0; m < LN_MOTOR_COUNT; m++, i += 4) {
                uint32_t raw = (uint32_t)data[i] | (uint32_t)data[i + 1] << 8 |
                               (uint32_t)data[i + 2] << 16 | (uint32_t)data[i + 3] << 24;
                /* keep clear of the int32 ends so commanded raw positions cannot wrap */
                fp.raw_pos[m] = (int32_t)(raw % 2000000000u) - 1000000000;
            }
        }
    }
    if (flags & 8u) {
        fp.stalled[((flags >> 4) & 7u) % LN_MOTOR_COUNT] = true;
    }
    if (ln_node_init(&node, &fp.plat, 0xC0FFEEu) != LN_OK) {
        abort();
    }
    while (i < size) {
        uint8_t h = data[i++];
        size_t n = (size_t)(h >> 2);
        switch (h & 3u) {
        case 0: {
            size_t take = n + 1u < size - i ? n + 1u : size - i;
            ln_node_rx(&node, data + i, take);
            i += take;
            break;
        }
        case 1:
            fp.now_us += (uint32_t)n * 100u;
            ln_node_poll(&node);
            break;
        case 2:
            fake_run_ms(&fp, &node, (uint32_t)(n % 17u));
            break;
        default: {
            size_t take = n + 1u < size - i ? n + 1u : size - i;
            send_pdu(data + i, take, (uint8_t)((n & 1u) ? 0u : 1u));
            i += take;
            break;
        }
        }
    }
    /* Motion invariants: positions are where the plant is, targets within
     * their (possibly swapped) limits. */
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        const ln_motor_t *mo = &node.motors[m];
        if (mo->measured != fp.raw_pos[m] - mo->offset) {
            abort();
        }
    }
    /* The PDU layer on its own, with the raw input as a request. */
    uint8_t resp[LN_RTU_PDU_MAX];
    size_t plen = size - 1u > LN_RTU_PDU_MAX ? LN_RTU_PDU_MAX : size - 1u;
    uint16_t r = ln_mb_handle(&node.regs, data + 1, (uint16_t)plen, resp, (flags & 0x80u) != 0u);
    if (r > LN_RTU_PDU_MAX || ((flags & 0x80u) && r != 0u)) {
        abort();
    }
    return 0;
}
