#include "lampnode/modbus_rtu.h"

#include <string.h>

#include "lampnode/crc16.h"

uint32_t ln_rtu_t35_us(uint32_t baud)
{
    if (baud == 0u) {
        return 1750u;
    }
    if (baud > 19200u) {
        return 1750u;
    }
    /* 3.5 chars * 11 bits * 1e6 us / baud, rounded up. */
    return (38500000u + baud - 1u) / baud;
}

void ln_rtu_init(ln_rtu_t *rtu, uint32_t t35_us, ln_rtu_frame_fn on_frame, void *ctx)
{
    memset(rtu, 0, sizeof(*rtu));
    rtu->t35_us = t35_us;
    rtu->on_frame = on_frame;
    rtu->ctx = ctx;
}

static int crc_ok(const uint8_t *frame, uint16_t len)
{
    if (len < 4u) {
        return 0;
    }
    uint16_t crc = ln_crc16(frame, (size_t)(len - 2u));
    return frame[len - 2u] == (uint8_t)(crc & 0xFFu) && frame[len - 1u] == (uint8_t)(crc >> 8);
}

int ln_rtu_request_length(const uint8_t *buf, uint16_t len)
{
    if (len < 2u) {
        return -1;
    }
    switch (buf[1]) {
    case 0x07: /* read exception status */
    case 0x0B: /* get comm event counter */
    case 0x0C: /* get comm event log */
    case 0x11: /* report server id */
        return 4;
    case 0x01:
    case 0x02:
    case 0x03:
    case 0x04:
    case 0x05:
    case 0x06:
    case 0x08: /* diagnostics with one data word; longer ones end by silence */
        return 8;
    case 0x16: /* mask write register */
        return 10;
    case 0x0F:
    case 0x10:
        if (len < 7u) {
            return -1;
        }
        return 9 + buf[6];
    case 0x17: /* read/write multiple registers */
        if (len < 11u) {
            return -1;
        }
        return 13 + buf[10];
    default:
        return 0;
    }
}

static void deliver(ln_rtu_t *rtu, uint16_t offset, uint16_t len)
{
    rtu->stats.frames++;
    rtu->stats.noise_bytes += offset;
    /* Copy out first: the callback may transmit, and a port may feed
     * loop-back bytes in the same call chain. */
    uint8_t frame[LN_RTU_ADU_MAX];
    memcpy(frame, rtu->buf + offset, len);
    rtu->len = 0;
    rtu->overrun = 0;
    if (rtu->on_frame != NULL) {
        rtu->on_frame(rtu->ctx, frame, len);
    }
}

/* Is there a complete request ending exactly at the end of the buffer? */
static void try_length_rule(ln_rtu_t *rtu)
{
    for (uint16_t k = 0; k + 4u <= rtu->len; k++) {
        if (rtu->buf[k] > 247u) {
            continue; /* not a unit id */
        }
        int want = ln_rtu_request_length(rtu->buf + k, (uint16_t)(rtu->len - k));
        if (want <= 0 || (uint32_t)k + (uint32_t)want != rtu->len) {
            continue;
        }
        if (crc_ok(rtu->buf + k, (uint16_t)want)) {
            deliver(rtu, k, (uint16_t)want);
            return;
        }
    }
}

static void end_of_frame(ln_rtu_t *rtu)
{
    if (rtu->len == 0u) {
        return;
    }
    if (!rtu->overrun && crc_ok(rtu->buf, rtu->len)) {
        deliver(rtu, 0, rtu->len);
        return;
    }
    if (rtu->overrun) {
        rtu->stats.overruns++;
    } else {
        rtu->stats.crc_errors++;
    }
    rtu->len = 0;
    rtu->overrun = 0;
}

void ln_rtu_poll(ln_rtu_t *rtu, uint32_t now_us)
{
    if (rtu->have_bytes && rtu->len > 0u && (uint32_t)(now_us - rtu->last_us) >= rtu->t35_us) {
        end_of_frame(rtu);
    }
}

void ln_rtu_feed(ln_rtu_t *rtu, const uint8_t *data, size_t n, uint32_t now_us)
{
    for (size_t i = 0; i < n; i++) {
        ln_rtu_poll(rtu, now_us);
        if (rtu->len == LN_RTU_ADU_MAX) {
            memmove(rtu->buf, rtu->buf + 1, LN_RTU_ADU_MAX - 1u);
            rtu->len--;
            rtu->overrun = 1;
        }
        rtu->buf[rtu->len++] = data[i];
        rtu->last_us = now_us;
        rtu->have_bytes = 1;
        try_length_rule(rtu);
    }
}

uint16_t ln_rtu_seal(uint8_t *adu, uint16_t len)
{
    uint16_t crc = ln_crc16(adu, len);
    adu[len] = (uint8_t)(crc & 0xFFu);
    adu[len + 1u] = (uint8_t)(crc >> 8);
    return (uint16_t)(len + 2u);
}
