/* RTU frame assembly: silence rule, length rule, noise, over-long frames,
 * and unit-id filtering at the node. */
#include <string.h>

#include "fake_platform.h"
#include "lampnode/crc16.h"
#include "lampnode/modbus_rtu.h"
#include "test_util.h"

typedef struct capture {
    unsigned count;
    uint8_t last[LN_RTU_ADU_MAX];
    uint16_t last_len;
    uint16_t lens[16];
} capture_t;

static void on_frame(void *ctx, const uint8_t *adu, uint16_t len)
{
    capture_t *c = ctx;
    if (c->count < 16u) {
        c->lens[c->count] = len;
    }
    c->count++;
    memcpy(c->last, adu, len);
    c->last_len = len;
}

/* 01 03 0000 0001 + CRC: read 1 holding register from unit 1. */
static const uint8_t READ1[8] = {0x01, 0x03, 0x00, 0x00, 0x00, 0x01, 0x84, 0x0A};

static void t35_values(void)
{
    CHECK_EQ(ln_rtu_t35_us(9600), 4011);   /* 3.5 * 11 / 9600 s = 4010.4 us, rounded up */
    CHECK_EQ(ln_rtu_t35_us(19200), 2006);  /* 2005.2 us */
    CHECK_EQ(ln_rtu_t35_us(38400), 1750);  /* fixed above 19200 baud */
    CHECK_EQ(ln_rtu_t35_us(115200), 1750);
}

static void whole_frame_byte_by_byte(void)
{
    ln_rtu_t r;
    capture_t c = {0};
    ln_rtu_init(&r, 1750, on_frame, &c);
    for (unsigned i = 0; i < sizeof READ1; i++) {
        ln_rtu_feed(&r, READ1 + i, 1, 100u * i); /* 100 us per byte */
    }
    CHECK_EQ(c.count, 1);
    CHECK_EQ(c.last_len, 8);
    CHECK(memcmp(c.last, READ1, 8) == 0);
}

static void split_across_reads(void)
{
    ln_rtu_t r;
    capture_t c = {0};
    ln_rtu_init(&r, 1750, on_frame, &c);
    ln_rtu_feed(&r, READ1, 3, 1000);
    ln_rtu_poll(&r, 2000); /* 1000 us later: still inside the frame */
    CHECK_EQ(c.count, 0);
    ln_rtu_feed(&r, READ1 + 3, 5, 2500);
    CHECK_EQ(c.count, 1);
    CHECK_EQ(r.stats.noise_bytes, 0);
}

static void gap_inside_frame_breaks_it(void)
{
    ln_rtu_t r;
    capture_t c = {0};
    ln_rtu_init(&r, 1750, on_frame, &c);
    ln_rtu_feed(&r, READ1, 3, 1000);
    ln_rtu_feed(&r, READ1 + 3, 5, 1000 + 1750); /* exactly t3.5 later: a new frame */
    ln_rtu_poll(&r, 10000);
    CHECK_EQ(c.count, 0);
    CHECK_EQ(r.stats.crc_errors, 2);
}

static void back_to_back_in_one_read(void)
{
    ln_rtu_t r;
    capture_t c = {0};
    ln_rtu_init(&r, 1750, on_frame, &c);
    uint8_t two[16];
    memcpy(two, READ1, 8);
    memcpy(two + 8, READ1, 8);
    two[8] = 0x02; /* second frame to unit 2: fix its CRC */
    uint16_t crc = ln_crc16(two + 8, 6);
    two[14] = (uint8_t)crc;
    two[15] = (uint8_t)(crc >> 8);
    ln_rtu_feed(&r, two, sizeof two, 5000);
    CHECK_EQ(c.count, 2);
    CHECK_EQ(c.last[0], 0x02);
}

static void noise_between_frames_with_silence(void)
{
    ln_rtu_t r;
    capture_t c = {0};
    ln_rtu_init(&r, 1750, on_frame, &c);
    const uint8_t noise[5] = {0xFF, 0x00, 0x13, 0x37, 0x55};
    ln_rtu_feed(&r, READ1, 8, 1000);
    ln_rtu_feed(&r, noise, 5, 5000);
    ln_rtu_feed(&r, READ1, 8, 10000);
    ln_rtu_poll(&r, 20000);
    CHECK_EQ(c.count, 2);
    CHECK_EQ(r.stats.crc_errors, 1);
}

static void noise_glued_to_frame(void)
{
    ln_rtu_t r;
    capture_t c = {0};
    ln_rtu_init(&r, 1750, on_frame, &c);
    uint8_t buf[13] = {0xFF, 0x00, 0x13, 0x37, 0x55};
    memcpy(buf + 5, READ1, 8);
    ln_rtu_feed(&r, buf, sizeof buf, 1000); /* no silence at all (a pty) */
    CHECK_EQ(c.count, 1);
    CHECK(memcmp(c.last, READ1, 8) == 0);
    CHECK_EQ(r.stats.noise_bytes, 5);
}

static void bad_crc_is_dropped(void)
{
    ln_rtu_t r;
    capture_t c = {0};
    ln_rtu_init(&r, 1750, on_frame, &c);
    uint8_t bad[8];
    memcpy(bad, READ1, 8);
    bad[7] ^= 0x01;
    ln_rtu_feed(&r, bad, 8, 1000);
    ln_rtu_poll(&r, 1000 + 1749);
    CHECK_EQ(c.count, 0);
    CHECK_EQ(r.len, 8); /* still waiting for silence */
    ln_rtu_poll(&r, 1000 + 1750);
    CHECK_EQ(c.count, 0);
    CHECK_EQ(r.len, 0);
    CHECK_EQ(r.stats.crc_errors, 1);
    /* The line recovers: the next good frame is taken. */
    ln_rtu_feed(&r, READ1, 8, 9000);
    CHECK_EQ(c.count, 1);
}

static void unknown_function_ends_by_silence(void)
{
    ln_rtu_t r;
    capture_t c = {0};
    ln_rtu_init(&r, 1750, on_frame, &c);
    uint8_t f[6] = {0x01, 0x41, 0xAA, 0xBB};
    uint16_t crc = ln_crc16(f, 4);
    f[4] = (uint8_t)crc;
    f[5] = (uint8_t)(crc >> 8);
    ln_rtu_feed(&r, f, 6, 1000);
    CHECK_EQ(c.count, 0); /* length unknown: wait */
    ln_rtu_poll(&r, 2749);
    CHECK_EQ(c.count, 0);
    ln_rtu_poll(&r, 2750);
    CHECK_EQ(c.count, 1);
    CHECK_EQ(c.last_len, 6);
}

static void over_long_frame_is_discarded(void)
{
    ln_rtu_t r;
    capture_t c = {0};
    ln_rtu_init(&r, 1750, on_frame, &c);
    uint8_t big[300];
    big[0] = 0x01;
    big[1] = 0x41; /* unknown function: only silence can end it */
    for (unsigned i = 2; i < 298; i++) {
        big[i] = (uint8_t)(0xC0u | (i & 0x0Fu)); /* bytes > 247: never a unit id */
    }
    uint16_t crc = ln_crc16(big, 298);
    big[298] = (uint8_t)crc;
    big[299] = (uint8_t)(crc >> 8);
    ln_rtu_feed(&r, big, sizeof big, 1000);
    CHECK_EQ(r.len, LN_RTU_ADU_MAX);
    ln_rtu_poll(&r, 10000);
    CHECK_EQ(c.count, 0);
    CHECK_EQ(r.stats.overruns, 1);
    CHECK_EQ(r.len, 0);
    ln_rtu_feed(&r, READ1, 8, 20000);
    CHECK_EQ(c.count, 1);
}

static void fc16_length_from_byte_count(void)
{
    ln_rtu_t r;
    capture_t c = {0};
    ln_rtu_init(&r, 1750, on_frame, &c);
    /* write 2 registers at 6: 01 10 0006 0002 04 0001 0002 + CRC = 13 bytes */
    uint8_t f[13] = {0x01, 0x10, 0x00, 0x06, 0x00, 0x02, 0x04, 0x00, 0x01, 0x00, 0x02};
    uint16_t crc = ln_crc16(f, 11);
    f[11] = (uint8_t)crc;
    f[12] = (uint8_t)(crc >> 8);
    CHECK_EQ(ln_rtu_request_length(f, 6), -1);
    CHECK_EQ(ln_rtu_request_length(f, 7), 13);
    ln_rtu_feed(&r, f, 12, 1000);
    CHECK_EQ(c.count, 0);
    ln_rtu_feed(&r, f + 12, 1, 1000);
    CHECK_EQ(c.count, 1);
    CHECK_EQ(c.last_len, 13);
}

/* ---- at the node: which frames get an answer ---------------------------- */

static void node_silence_rules(void)
{
    fake_platform_t f;
    ln_node_t node;
    fake_init(&f, false);
    CHECK_EQ(ln_node_init(&node, &f.plat, 7), LN_OK);
    uint8_t resp[FAKE_TX_MAX];
    const uint8_t read_pdu[5] = {0x03, 0x00, 0x00, 0x00, 0x01};

    CHECK_EQ(fake_request(&f, &node, 1, read_pdu, 5, resp), 7); /* ours: answered */
    CHECK_EQ(resp[0], 1);
    CHECK_EQ(fake_request(&f, &node, 2, read_pdu, 5, resp), 0); /* foreign: silence */
    CHECK_EQ(fake_request(&f, &node, 0, read_pdu, 5, resp), 0); /* broadcast read: silence */

    /* Bad CRC: silence, and it does not feed the watchdog either. */
    uint8_t adu[16];
    size_t n = fake_adu(1, read_pdu, 5, adu);
    adu[n - 1] ^= 0xFF;
    f.tx_len = 0;
    ln_node_rx(&node, adu, n);
    fake_run_ms(&f, &node, 10);
    CHECK_EQ(f.tx_len, 0);

    /* Broadcast write: acted on, no reply. */
    const uint8_t wr_pdu[5] = {0x06, 0x00, 0x06, 0x01, 0xF4}; /* fade_ms = 500 */
    CHECK_EQ(fake_request(&f, &node, 0, wr_pdu, 5, resp), 0);
    CHECK_EQ(node.hr[LN_HR_FADE_MS], 500);
    /* Broadcast with a bad value: not acted on, still no reply. */
    const uint8_t bad_pdu[5] = {0x06, 0x00, 0x09, 0x00, 0x00}; /* commit = 0 */
    CHECK_EQ(fake_request(&f, &node, 0, bad_pdu, 5, resp), 0);
    CHECK_EQ(node.commit_seq, 0);
}

static void node_responses_have_good_crc(void)
{
    fake_platform_t f;
    ln_node_t node;
    fake_init(&f, false);
    ln_node_init(&node, &f.plat, 7);
    uint8_t resp[FAKE_TX_MAX];
    const uint8_t read_pdu[5] = {0x04, 0x00, 0x00, 0x00, 0x14};
    size_t n = fake_request(&f, &node, 1, read_pdu, 5, resp);
    CHECK_EQ(n, 3 + 40 + 2);
    CHECK_EQ(ln_crc16(resp, n), 0);
}

int main(void)
{
    RUN(t35_values);
    RUN(whole_frame_byte_by_byte);
    RUN(split_across_reads);
    RUN(gap_inside_frame_breaks_it);
    RUN(back_to_back_in_one_read);
    RUN(noise_between_frames_with_silence);
    RUN(noise_glued_to_frame);
    RUN(bad_crc_is_dropped);
    RUN(unknown_function_ends_by_silence);
    RUN(over_long_frame_is_discarded);
    RUN(fc16_length_from_byte_count);
    RUN(node_silence_rules);
    RUN(node_responses_have_good_crc);
    return test_result();
}
