#include "iwdg.h"

#include "regs.h"

void iwdg_start(void)
{
    IWDG_KR = 0xCCCCu; /* start (LSI on) */
    IWDG_KR = 0x5555u; /* unlock PR/RLR */
    IWDG_PR = 3u;      /* /32: 1 kHz from the 32 kHz LSI */
    IWDG_RLR = IWDG_TIMEOUT_MS;
    for (uint32_t i = 0; (IWDG_SR & 3u) != 0u && i < 100000u; i++) {
    }
    IWDG_KR = 0xAAAAu;
}

void iwdg_refresh(void)
{
    IWDG_KR = 0xAAAAu;
}
