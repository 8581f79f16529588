/* CRC-16/MODBUS against published vectors. */
#include <string.h>

#include "lampnode/crc16.h"
#include "test_util.h"

static void check_value(void)
{
    const char *s = "123456789";
    CHECK_EQ(ln_crc16((const uint8_t *)s, strlen(s)), 0x4B37); /* CRC catalogue check */
}

static void empty_is_init(void)
{
    CHECK_EQ(ln_crc16(NULL, 0), 0xFFFF);
}

static void modbus_frames(void)
{
    /* Widely published request frames: the CRC goes low byte first. */
    const uint8_t a[] = {0x01, 0x03, 0x00, 0x00, 0x00, 0x01}; /* ... 84 0A */
    const uint8_t b[] = {0x01, 0x03, 0x00, 0x00, 0x00, 0x0A}; /* ... C5 CD */
    const uint8_t c[] = {0x11, 0x03, 0x00, 0x6B, 0x00, 0x03}; /* ... 76 87 (spec example) */
    CHECK_EQ(ln_crc16(a, sizeof a), 0x0A84);
    CHECK_EQ(ln_crc16(b, sizeof b), 0xCDC5);
    CHECK_EQ(ln_crc16(c, sizeof c), 0x8776);
}

static void incremental_matches_one_shot(void)
{
    const uint8_t d[] = "The quick brown fox";
    uint16_t crc = LN_CRC16_INIT;
    for (size_t i = 0; i < sizeof d - 1; i++) {
        crc = ln_crc16_update(crc, d + i, 1);
    }
    CHECK_EQ(crc, ln_crc16(d, sizeof d - 1));
}

static void frame_with_crc_has_zero_residue(void)
{
    /* Appending the CRC low byte first gives CRC 0 over the whole frame. */
    uint8_t f[8] = {0x01, 0x03, 0x00, 0x00, 0x00, 0x01, 0x84, 0x0A};
    CHECK_EQ(ln_crc16(f, sizeof f), 0x0000);
}

int main(void)
{
    RUN(check_value);
    RUN(empty_is_init);
    RUN(modbus_frames);
    RUN(incremental_matches_one_shot);
    RUN(frame_with_crc_has_zero_residue);
    return test_result();
}
