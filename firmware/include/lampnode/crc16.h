/* CRC-16/MODBUS: poly 0x8005 reflected (0xA001), init 0xFFFF, no final xor.
 * Check value: CRC of ASCII "123456789" is 0x4B37. On the wire the CRC is
 * sent low byte first. */
#ifndef LAMPNODE_CRC16_H
#define LAMPNODE_CRC16_H

#include <stddef.h>
#include <stdint.h>

#define LN_CRC16_INIT 0xFFFFu

/* Continue a CRC over len more bytes (start with LN_CRC16_INIT). */
uint16_t ln_crc16_update(uint16_t crc, const uint8_t *data, size_t len);

/* CRC of one buffer. */
uint16_t ln_crc16(const uint8_t *data, size_t len);

#endif
