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
 * The program ends early once FUZZ_MAX_TICKS control ticks have run: ticks
 * are the costly part, and a bounded cost per input keeps the rate of
 * inputs up (a stall needs 20 ticks, a watchdog trip watchdog_ms).
 * Finally the whole input is also handed to the PDU layer directly.
 *
 * Checked (abort() on violation, which the fuzzer reports as a crash):
 * - every transmitted frame: length 5..256, good CRC, carrying our unit id;
 * - the PDU layer never answers a broadcast;
 * - after every step, every motor's travel limits have lo <= hi (inverted
 *   limits are refused), and measured positions agree with the plant;
 * - targets within limits: after every frame the node acted on, each motor
 *   whose target changed (a commit) has target = clamp(setpoint, lo, hi) with
 *   the limits in force before the frame (a commit precedes any limit written
 *   in the same request) - unless the frame also stopped the motors
 *   (control bit3: the target becomes the stop point) or ticks ran since
 *   (the watchdog may stop them); commit_seq changing means every target
 *   obeys it.
 * Sanitizers catch the rest. */
#include <stdlib.h>
#include <string.h>

#include "fake_platform.h"
#include "lampnode/crc16.h"
#include "lampnode/modbus_pdu.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define FUZZ_MAX_TICKS 120u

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

/* ---- targets within limits ------------------------------------------- */

typedef struct before_frame {
    int pending;
    int stops;          /* the frame writes control with the stop bit */
    uint32_t ticks;     /* node.ticks when the frame was taken */
    uint16_t commit_seq;
    int32_t target[LN_MOTOR_COUNT];
    int32_t lo[LN_MOTOR_COUNT];
    int32_t hi[LN_MOTOR_COUNT];
} before_frame_t;

static before_frame_t before;

static int32_t hr_s16(uint16_t a)
{
    return ln_reg_s16(node.hr[a]);
}

static void check_limits_ordered(void)
{
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        if (hr_s16(LN_HR_LO(m)) > hr_s16(LN_HR_HI(m))) {
            abort();
        }
    }
}

/* Does this ADU (unit, PDU, CRC) write the control register with the stop bit? */
static int writes_stop(const uint8_t *adu, uint16_t len)
{
    const uint8_t *p = adu + 1;
    uint16_t n = (uint16_t)(len - 3u);
    if (n >= 5u && p[0] == 0x06u) {
        return ((p[1] << 8) | p[2]) == LN_HR_CONTROL && (p[4] & LN_CONTROL_STOP) != 0u;
    }
    if (n >= 6u && p[0] == 0x10u) {
        uint16_t addr = (uint16_t)((p[1] << 8) | p[2]);
        for (uint16_t k = 0; 6u + 2u * k + 1u < n; k++) {
            if (addr + k == LN_HR_CONTROL && (p[6 + 2 * k + 1] & LN_CONTROL_STOP) != 0u) {
                return 1;
            }
        }
    }
    return 0;
}

/* The previous frame's commit, if any, obeyed the limits of its time. */
static void check_after_frame(void)
{
    check_limits_ordered();
    if (!before.pending || before.stops || node.ticks != before.ticks) {
        before.pending = 0;
        return;
    }
    before.pending = 0;
    int committed = node.commit_seq != before.commit_seq;
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        int32_t t = node.motors[m].target;
        if (!committed && t == before.target[m]) {
            continue;
        }
        int32_t sp = hr_s16(LN_HR_SP(m));
        int32_t want = sp < before.lo[m] ? before.lo[m] : (sp > before.hi[m] ? before.hi[m] : sp);
        if (t != want || t < before.lo[m] || t > before.hi[m]) {
            abort();
        }
    }
}

static bool on_request(void *ctx, const uint8_t *adu, uint16_t len)
{
    (void)ctx;
    check_after_frame();
    before.pending = 1;
    before.stops = writes_stop(adu, len);
    before.ticks = node.ticks;
    before.commit_seq = node.commit_seq;
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        before.target[m] = node.motors[m].target;
        before.lo[m] = hr_s16(LN_HR_LO(m));
        before.hi[m] = hr_s16(LN_HR_HI(m));
    }
    return true;
}

static void rx_checked(const uint8_t *d, size_t n)
{
    ln_node_rx(&node, d, n);
    check_after_frame();
}

static void poll_checked(void)
{
    ln_node_poll(&node);
    check_after_frame();
}

/* ---- the program ------------------------------------------------------- */

static void send_pdu(const uint8_t *pdu, size_t n, uint8_t unit)
{
    uint8_t adu[LN_RTU_ADU_MAX + 8];
    if (n > LN_RTU_PDU_MAX) {
        n = LN_RTU_PDU_MAX;
    }
    size_t len = fake_adu(unit, pdu, n, adu);
    fp.now_us += 4000u; /* silence first */
    poll_checked();
    rx_checked(adu, len);
    fp.now_us += 4000u; /* and after: silence-framed PDUs complete too */
    poll_checked();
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
    fp.plat.accept_request = on_request;
    before.pending = 0;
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
    while (i < size && node.ticks < FUZZ_MAX_TICKS) {
        uint8_t h = data[i++];
        size_t n = (size_t)(h >> 2);
        switch (h & 3u) {
        case 0: {
            size_t take = n + 1u < size - i ? n + 1u : size - i;
            rx_checked(data + i, take);
            i += take;
            break;
        }
        case 1:
            fp.now_us += (uint32_t)n * 100u;
            poll_checked();
            break;
        case 2:
            fake_run_ms(&fp, &node, (uint32_t)(n % 17u));
            check_after_frame();
            break;
        default: {
            size_t take = n + 1u < size - i ? n + 1u : size - i;
            send_pdu(data + i, take, (uint8_t)((n & 1u) ? 0u : 1u));
            i += take;
            break;
        }
        }
    }
    /* Motion invariant: positions are where the plant is. */
    check_after_frame();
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
