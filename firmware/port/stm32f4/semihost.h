/* ARM semihosting (the debug-probe host calls QEMU serves with
 * -semihosting-config enable=on,target=native). Used only by the emulated
 * board: its command line, and the host file standing in for the EEPROM.
 * On a real board without a debugger a semihosting call faults, so the real
 * board never makes one. */
#ifndef LN_STM32F4_SEMIHOST_H
#define LN_STM32F4_SEMIHOST_H

#include <stdint.h>

#define SH_MODE_RB 1u
#define SH_MODE_WB 5u

int32_t sh_open(const char *path, uint32_t mode);
int32_t sh_close(int32_t fd);
/* Bytes NOT transferred (0 = all), or -1. */
int32_t sh_read(int32_t fd, uint8_t *buf, uint32_t len);
int32_t sh_write(int32_t fd, const uint8_t *buf, uint32_t len);
int32_t sh_rename(const char *from, const char *to);
int32_t sh_remove(const char *path);
/* The command line QEMU was given (arg=... options), NUL-terminated. */
int32_t sh_cmdline(char *buf, uint32_t len);

#endif
