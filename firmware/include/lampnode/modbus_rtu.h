/* Modbus RTU frame assembly (the serial-line layer).
 *
 * Bytes go in with a microsecond timestamp; complete frames with a good CRC
 * come out through a callback. Two rules close a frame:
 *
 *  1. Silence: a gap of at least t3.5 (3.5 character times, 11 bits per
 *     character; fixed 1750 us above 19200 baud as the Modbus serial-line
 *     spec recommends) ends the frame. The whole buffer is then one frame
 *     if its CRC is good (this is how unknown function codes and FC08 with
 *     longer data are received), else it is discarded as noise.
 *  2. Length: request lengths follow from the function code (FC16 from its
 *     byte count). As soon as the bytes from some offset k form a complete
 *     request of that length with a good CRC, it is delivered and bytes
 *     before k are dropped as noise. This is needed on links with no line
 *     timing (pseudo-terminals, USB adapters) where back-to-back frames
 *     arrive in one read; on a real line it only answers earlier.
 *
 * The buffer holds LN_RTU_ADU_MAX bytes; a longer run without a frame
 * slides (oldest byte dropped) and, when silence finally comes, the
 * over-long buffer is discarded rather than parsed.
 *
 * A random byte string passes the CRC with probability 1/65536 per
 * candidate offset; that is inherent in RTU.
 */
#ifndef LAMPNODE_MODBUS_RTU_H
#define LAMPNODE_MODBUS_RTU_H

#include <stddef.h>
#include <stdint.h>

#define LN_RTU_ADU_MAX 256u /* unit id + PDU (<= 253) + CRC */
#define LN_RTU_PDU_MAX 253u

/* A complete frame with a good CRC, any unit id; len includes the CRC. */
typedef void (*ln_rtu_frame_fn)(void *ctx, const uint8_t *adu, uint16_t len);

typedef struct ln_rtu_stats {
    uint32_t frames;       /* frames delivered                       */
    uint32_t crc_errors;   /* buffers discarded at silence           */
    uint32_t noise_bytes;  /* bytes skipped before a delivered frame */
    uint32_t overruns;     /* over-long buffers                      */
} ln_rtu_stats_t;

typedef struct ln_rtu {
    uint8_t buf[LN_RTU_ADU_MAX];
    uint16_t len;
    uint8_t overrun;      /* buffer slid since the last silence */
    uint8_t have_bytes;   /* last_us is valid                   */
    uint32_t last_us;     /* timestamp of the last byte         */
    uint32_t t35_us;      /* silence threshold                  */
    ln_rtu_frame_fn on_frame;
    void *ctx;
    ln_rtu_stats_t stats;
} ln_rtu_t;

/* t3.5 in microseconds for a baud rate (11-bit characters). */
uint32_t ln_rtu_t35_us(uint32_t baud);

void ln_rtu_init(ln_rtu_t *rtu, uint32_t t35_us, ln_rtu_frame_fn on_frame, void *ctx);

/* Bytes received at time now_us (all of them; a UART ISR feeding one byte
 * at a time gives exact timing). */
void ln_rtu_feed(ln_rtu_t *rtu, const uint8_t *data, size_t n, uint32_t now_us);

/* Call regularly: closes the pending frame once t3.5 has passed. */
void ln_rtu_poll(ln_rtu_t *rtu, uint32_t now_us);

/* Expected total ADU length (CRC included) of a request starting at buf,
 * given len available bytes: >0 the length, 0 unknown function code (only
 * silence can end it), -1 need more bytes to tell. */
int ln_rtu_request_length(const uint8_t *buf, uint16_t len);

/* Append the CRC to a frame of len bytes (buffer must have 2 spare bytes);
 * returns the new length. */
uint16_t ln_rtu_seal(uint8_t *adu, uint16_t len);

#endif
