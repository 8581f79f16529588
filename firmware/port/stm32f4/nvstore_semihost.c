#include "nvstore.h"

#include <stddef.h>

#include "semihost.h"

/* The file is lampnode-sim's: 256 bytes, the image at 0 (either simulator reads the other's). */
#define NV_FILE_SIZE 256u
static uint8_t image[NV_FILE_SIZE];
static const char *file;
static char tmp[160];

void nv_init(const char *path)
{
    for (uint32_t i = 0; i < NV_FILE_SIZE; i++) {
        image[i] = 0xFFu;
    }
    file = path;
    if (path == NULL) {
        return;
    }
    int32_t fd = sh_open(path, SH_MODE_RB);
    if (fd >= 0) { /* missing: blank; a short file leaves the rest blank */
        (void)sh_read(fd, image, NV_FILE_SIZE);
        (void)sh_close(fd);
    }
}

ln_err_t nv_read(uint16_t addr, uint8_t *data, uint16_t len)
{
    if ((uint32_t)addr + len > NV_SIZE) {
        return LN_ERR_IO;
    }
    for (uint16_t i = 0; i < len; i++) {
        data[i] = image[addr + i];
    }
    return LN_OK;
}

static ln_err_t save_file(void)
{
    uint32_t n = 0;
    while (file[n] != '\0' && n + 5u < sizeof tmp) {
        tmp[n] = file[n];
        n++;
    }
    if (file[n] != '\0') {
        return LN_ERR_IO;
    }
    tmp[n] = '.', tmp[n + 1u] = 't', tmp[n + 2u] = 'm', tmp[n + 3u] = 'p', tmp[n + 4u] = '\0';
    int32_t fd = sh_open(tmp, SH_MODE_WB);
    if (fd < 0) {
        return LN_ERR_IO;
    }
    int32_t left = sh_write(fd, image, NV_FILE_SIZE);
    if (sh_close(fd) != 0 || left != 0 || sh_rename(tmp, file) != 0) {
        (void)sh_remove(tmp);
        return LN_ERR_IO;
    }
    return LN_OK;
}

ln_err_t nv_write(uint16_t addr, const uint8_t *data, uint16_t len)
{
    if ((uint32_t)addr + len > NV_SIZE) {
        return LN_ERR_IO;
    }
    for (uint16_t i = 0; i < len; i++) {
        image[addr + i] = data[i];
    }
    return file != NULL ? save_file() : LN_OK;
}
