/* The independent watchdog (IWDG, clocked by the 32 kHz LSI): resets the
 * part if the main loop stops refreshing it for IWDG_TIMEOUT_MS. QEMU does not
 * emulate it (writes are ignored there), so it bites only on a real board. */
#ifndef LN_STM32F4_IWDG_H
#define LN_STM32F4_IWDG_H

#define IWDG_TIMEOUT_MS 1000u /* > the 500 ms worst-case erase of a 16 KiB sector */

void iwdg_start(void);
void iwdg_refresh(void);

#endif
