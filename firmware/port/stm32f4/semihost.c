#include "semihost.h"

static int32_t sh_call(uint32_t op, void *args)
{
    register uint32_t r0 __asm__("r0") = op;
    register void *r1 __asm__("r1") = args;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return (int32_t)r0;
}

static uint32_t len_of(const char *s)
{
    uint32_t n = 0;
    while (s[n] != '\0') {
        n++;
    }
    return n;
}

int32_t sh_open(const char *path, uint32_t mode)
{
    uint32_t a[3] = {(uint32_t)(uintptr_t)path, mode, len_of(path)};
    return sh_call(0x01u, a);
}

int32_t sh_close(int32_t fd)
{
    uint32_t a[1] = {(uint32_t)fd};
    return sh_call(0x02u, a);
}

int32_t sh_write(int32_t fd, const uint8_t *buf, uint32_t len)
{
    uint32_t a[3] = {(uint32_t)fd, (uint32_t)(uintptr_t)buf, len};
    return sh_call(0x05u, a);
}

int32_t sh_read(int32_t fd, uint8_t *buf, uint32_t len)
{
    uint32_t a[3] = {(uint32_t)fd, (uint32_t)(uintptr_t)buf, len};
    return sh_call(0x06u, a);
}

int32_t sh_remove(const char *path)
{
    uint32_t a[2] = {(uint32_t)(uintptr_t)path, len_of(path)};
    return sh_call(0x0Eu, a);
}

int32_t sh_rename(const char *from, const char *to)
{
    uint32_t a[4] = {(uint32_t)(uintptr_t)from, len_of(from), (uint32_t)(uintptr_t)to,
                     len_of(to)};
    return sh_call(0x0Fu, a);
}

int32_t sh_cmdline(char *buf, uint32_t len)
{
    uint32_t a[2] = {(uint32_t)(uintptr_t)buf, len};
    int32_t r = sh_call(0x15u, a);
    if (r != 0) {
        buf[0] = '\0';
    }
    return r;
}
