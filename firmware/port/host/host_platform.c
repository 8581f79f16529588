#include "host_platform.h"

#include "eeprom_file.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

static uint64_t mono_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

static ln_err_t h_uart_write(void *ctx, const uint8_t *data, uint16_t len)
{
    host_platform_t *h = ctx;
    /* Anything still unread by the client belongs to an earlier exchange it
     * gave up on; a new request means it is done with it. */
    if (h->slave_fd >= 0) {
        tcflush(h->slave_fd, TCIFLUSH);
    }
    size_t off = 0;
    int spins = 0;
    while (off < len) {
        ssize_t n = write(h->master_fd, data + off, len - off);
        if (n > 0) {
            off += (size_t)n;
        } else if (n < 0 && (errno == EAGAIN || errno == EINTR) && spins++ < 1000) {
            usleep(100);
        } else {
            return LN_ERR_IO;
        }
    }
    h->tx_frames++;
    return LN_OK;
}

static uint32_t h_millis(void *ctx)
{
    (void)ctx;
    return (uint32_t)(mono_us() / 1000u);
}

static uint32_t h_micros(void *ctx)
{
    (void)ctx;
    return (uint32_t)mono_us();
}

static void h_set_level(void *ctx, uint16_t duty)
{
    host_platform_t *h = ctx;
    h->duty = duty;
}

static void h_motor_command(void *ctx, uint8_t motor, int32_t raw)
{
    host_platform_t *h = ctx;
    if (motor < LN_MOTOR_COUNT && !h->stalled[motor]) {
        h->raw_pos[motor] = raw;
    }
}

static int32_t h_motor_position(void *ctx, uint8_t motor)
{
    const host_platform_t *h = ctx;
    return motor < LN_MOTOR_COUNT ? h->raw_pos[motor] : 0;
}

static bool h_home_switch(void *ctx, uint8_t motor)
{
    const host_platform_t *h = ctx;
    return motor < LN_MOTOR_COUNT && h->raw_pos[motor] <= 0;
}

static ln_err_t h_eeprom_read(void *ctx, uint16_t addr, uint8_t *data, uint16_t len)
{
    const host_platform_t *h = ctx;
    if ((size_t)addr + len > HOST_EEPROM_SIZE) {
        return LN_ERR_IO;
    }
    memcpy(data, h->eeprom + addr, len);
    return LN_OK;
}

static ln_err_t h_eeprom_write(void *ctx, uint16_t addr, const uint8_t *data, uint16_t len)
{
    host_platform_t *h = ctx;
    if ((size_t)addr + len > HOST_EEPROM_SIZE) {
        return LN_ERR_IO;
    }
    memcpy(h->eeprom + addr, data, len);
    if (h->eeprom_path != NULL &&
        host_eeprom_save(h->eeprom_path, h->eeprom, HOST_EEPROM_SIZE) != 0) {
        return LN_ERR_IO;
    }
    return LN_OK;
}

static bool h_accept(void *ctx, const uint8_t *adu, uint16_t len)
{
    host_platform_t *h = ctx;
    (void)adu;
    (void)len;
    h->requests++;
    if (h->drop_every != 0u && h->requests % h->drop_every == 0u) {
        h->dropped++;
        return false;
    }
    return true;
}

int host_platform_init(host_platform_t *h, const char *eeprom_path, char *why, size_t why_len)
{
    memset(h, 0, sizeof(*h));
    h->master_fd = -1;
    h->slave_fd = -1;
    memset(h->eeprom, 0xFF, sizeof h->eeprom);
    h->eeprom_path = eeprom_path;
    h->plat.ctx = h;
    h->plat.uart_write = h_uart_write;
    h->plat.millis = h_millis;
    h->plat.micros = h_micros;
    h->plat.set_level = h_set_level;
    h->plat.motor_command = h_motor_command;
    h->plat.motor_position = h_motor_position;
    h->plat.home_switch = h_home_switch;
    h->plat.eeprom_read = h_eeprom_read;
    h->plat.eeprom_write = h_eeprom_write;
    h->plat.accept_request = h_accept;
    if (eeprom_path == NULL) {
        return 0;
    }
    return host_eeprom_load(eeprom_path, h->eeprom, HOST_EEPROM_SIZE, why, why_len);
}

static speed_t speed_of(uint32_t baud)
{
    switch (baud) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    default: return B115200;
    }
}

int host_open_pty(host_platform_t *h, uint32_t baud, char *path, unsigned len)
{
    int m = posix_openpt(O_RDWR | O_NOCTTY);
    if (m < 0) {
        return -1;
    }
    if (grantpt(m) != 0 || unlockpt(m) != 0) {
        close(m);
        return -1;
    }
    const char *name = ptsname(m);
    if (name == NULL || strlen(name) + 1 > len) {
        close(m);
        errno = ENAMETOOLONG;
        return -1;
    }
    strcpy(path, name);
    int s = open(path, O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (s < 0) {
        close(m);
        return -1;
    }
    struct termios t;
    if (tcgetattr(s, &t) == 0) {
        cfmakeraw(&t); /* no echo, no line editing, 8N1 */
        t.c_lflag &= (tcflag_t)~(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
        t.c_cflag |= CLOCAL | CREAD;
        cfsetispeed(&t, speed_of(baud));
        cfsetospeed(&t, speed_of(baud));
        tcsetattr(s, TCSANOW, &t);
    }
    int fl = fcntl(m, F_GETFL);
    fcntl(m, F_SETFL, fl | O_NONBLOCK);
    h->master_fd = m;
    h->slave_fd = s;
    return 0;
}

void host_close(host_platform_t *h)
{
    if (h->slave_fd >= 0) {
        close(h->slave_fd);
        h->slave_fd = -1;
    }
    if (h->master_fd >= 0) {
        close(h->master_fd);
        h->master_fd = -1;
    }
}

int host_motor_index(const char *s)
{
    for (int m = 0; m < LN_MOTOR_COUNT; m++) {
        if (strcmp(s, ln_motor_names[m]) == 0) {
            return m;
        }
    }
    char *end = NULL;
    long v = strtol(s, &end, 10);
    if (end != s && *end == '\0' && v >= 0 && v < LN_MOTOR_COUNT) {
        return (int)v;
    }
    return -1;
}
