#include "nvstore.h"

#include <stdbool.h>

#include "iwdg.h"
#include "regs.h"

#define NV_SECTOR 2u
#define NV_ADDR 0x08008000u /* sector 2, 16 KiB; see stm32f405.ld */

void nv_init(const char *path)
{
    (void)path;
}

ln_err_t nv_read(uint16_t addr, uint8_t *data, uint16_t len)
{
    if ((uint32_t)addr + len > NV_SIZE) {
        return LN_ERR_IO;
    }
    const volatile uint8_t *src = (const volatile uint8_t *)(uintptr_t)(NV_ADDR + addr);
    for (uint16_t i = 0; i < len; i++) {
        data[i] = src[i];
    }
    return LN_OK;
}

static bool wait_ready(void)
{
    for (uint32_t i = 0; (FLASH_SR & FLASH_SR_BSY) != 0u; i++) {
        iwdg_refresh(); /* a sector erase takes up to 500 ms */
        if (i > 100000000u) {
            return false;
        }
    }
    return (FLASH_SR & FLASH_SR_ERRORS) == 0u;
}

static ln_err_t program(const uint8_t *img)
{
    FLASH_SR = FLASH_SR_ERRORS; /* clear stale error flags (write 1 to clear) */
    if (!wait_ready()) {
        return LN_ERR_IO;
    }
    FLASH_CR = FLASH_CR_PSIZE_X8 | FLASH_CR_SER | (NV_SECTOR << FLASH_CR_SNB_SHIFT);
    FLASH_CR |= FLASH_CR_STRT;
    bool ok = wait_ready();
    FLASH_CR = FLASH_CR_PSIZE_X8 | FLASH_CR_PG;
    volatile uint8_t *dst = (volatile uint8_t *)(uintptr_t)NV_ADDR;
    for (uint32_t i = 0; ok && i < NV_SIZE; i++) {
        dst[i] = img[i];
        ok = wait_ready();
    }
    FLASH_CR = 0u;
    return ok ? LN_OK : LN_ERR_IO;
}

ln_err_t nv_write(uint16_t addr, const uint8_t *data, uint16_t len)
{
    if ((uint32_t)addr + len > NV_SIZE) {
        return LN_ERR_IO;
    }
    uint8_t img[NV_SIZE];
    (void)nv_read(0u, img, NV_SIZE);
    bool same = true;
    for (uint16_t i = 0; i < len; i++) {
        same = same && img[addr + i] == data[i];
        img[addr + i] = data[i];
    }
    if (same) {
        return LN_OK;
    }
    FLASH_KEYR = 0x45670123u; /* unlock */
    FLASH_KEYR = 0xCDEF89ABu;
    ln_err_t err = program(img);
    FLASH_CR = FLASH_CR_LOCK;
    uint8_t back[NV_SIZE];
    (void)nv_read(0u, back, NV_SIZE);
    for (uint32_t i = 0; err == LN_OK && i < NV_SIZE; i++) {
        err = back[i] == img[i] ? LN_OK : LN_ERR_IO;
    }
    return err;
}
