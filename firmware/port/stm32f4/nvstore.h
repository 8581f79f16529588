/* Non-volatile storage for the settings image (the core's "EEPROM").
 *
 * Real board (nvstore_flash.c): flash sector 2 (16 KiB at 0x08008000, kept
 * out of the program by the linker script) holds a NV_SIZE-byte image; a
 * save erases the sector and programs the image byte by byte, then reads it
 * back. (One sector per save: ~10^4 erase cycles are ~10^4 saves; a saved
 * image that is unchanged is not rewritten.)
 * Emulated board (nvstore_semihost.c): QEMU models the STM32's flash as ROM
 * and its flash interface not at all, so the image lives in RAM and, given a
 * path, in a host file through semihosting (lampnode-sim's 256-byte file
 * format; read at start, written to PATH.tmp and renamed over PATH on every
 * save). mcu-sim refuses a PATH that is not a regular file at start; a link
 * planted at PATH later is replaced by the save, not followed (semihosting has
 * no lstat to refuse it as lampnode-sim does). */
#ifndef LN_STM32F4_NVSTORE_H
#define LN_STM32F4_NVSTORE_H

#include <stdint.h>

#include "lampnode/error.h"

#define NV_SIZE 64u

void nv_init(const char *path); /* path: emulated board only; NULL = RAM only */
ln_err_t nv_read(uint16_t addr, uint8_t *data, uint16_t len);
ln_err_t nv_write(uint16_t addr, const uint8_t *data, uint16_t len);

#endif
