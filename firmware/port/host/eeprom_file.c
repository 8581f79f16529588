#include "eeprom_file.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static const char *kind_of(mode_t mode)
{
    if (S_ISLNK(mode)) {
        return "a symbolic link";
    }
    if (S_ISFIFO(mode)) {
        return "a FIFO";
    }
    if (S_ISCHR(mode)) {
        return "a character device";
    }
    if (S_ISBLK(mode)) {
        return "a block device";
    }
    if (S_ISDIR(mode)) {
        return "a directory";
    }
    if (S_ISSOCK(mode)) {
        return "a socket";
    }
    return "not a regular file";
}

/* The directory part of path ("." if none) into dir; 0, or -1 if too long. */
static int dir_of(const char *path, char *dir, size_t len)
{
    const char *slash = strrchr(path, '/');
    if (slash == NULL) {
        return snprintf(dir, len, ".") < (int)len ? 0 : -1;
    }
    size_t n = slash == path ? 1u : (size_t)(slash - path);
    if (n + 1u > len) {
        return -1;
    }
    memcpy(dir, path, n);
    dir[n] = '\0';
    return 0;
}

/* A missing PATH is a blank EEPROM if its directory exists. */
static int check_new_file(const char *path, char *why, size_t why_len)
{
    char dir[4096];
    struct stat st;
    if (dir_of(path, dir, sizeof dir) != 0) {
        snprintf(why, why_len, "path too long");
        return -1;
    }
    if (stat(dir, &st) != 0 || !S_ISDIR(st.st_mode)) {
        snprintf(why, why_len, "no such directory %s", dir);
        return -1;
    }
    return 0;
}

int host_eeprom_load(const char *path, uint8_t *image, size_t size, char *why, size_t why_len)
{
    struct stat st;
    if (lstat(path, &st) != 0) {
        if (errno == ENOENT) {
            return check_new_file(path, why, why_len);
        }
        snprintf(why, why_len, "%s", strerror(errno));
        return -1;
    }
    if (!S_ISREG(st.st_mode)) { /* refused without opening it */
        snprintf(why, why_len, "is %s, not a regular file: refused", kind_of(st.st_mode));
        return -1;
    }
    int fd = open(path, O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
    struct stat fst;
    if (fd < 0 || fstat(fd, &fst) != 0 || !S_ISREG(fst.st_mode)) {
        snprintf(why, why_len, "%s", fd < 0 ? strerror(errno) : "changed while opened: refused");
        if (fd >= 0) {
            close(fd);
        }
        return -1;
    }
    size_t got = 0;
    while (got < size) {
        ssize_t n = read(fd, image + got, size - got);
        if (n < 0 && errno == EINTR) {
            continue;
        }
        if (n < 0) {
            snprintf(why, why_len, "%s", strerror(errno));
            close(fd);
            return -1;
        }
        if (n == 0) {
            break; /* a short file leaves the rest blank */
        }
        got += (size_t)n;
    }
    close(fd);
    return 0;
}

static int write_all(int fd, const uint8_t *data, size_t size)
{
    size_t off = 0;
    while (off < size) {
        ssize_t n = write(fd, data + off, size - off);
        if (n < 0 && errno == EINTR) {
            continue;
        }
        if (n <= 0) {
            return -1;
        }
        off += (size_t)n;
    }
    return 0;
}

int host_eeprom_save(const char *path, const uint8_t *image, size_t size)
{
    char dir[4096];
    char tmp[4096 + 32];
    const char *slash = strrchr(path, '/');
    if (dir_of(path, dir, sizeof dir) != 0 ||
        snprintf(tmp, sizeof tmp, "%s/.%s.XXXXXX", dir, slash ? slash + 1 : path) >=
            (int)sizeof tmp) {
        errno = ENAMETOOLONG;
        return -1;
    }
    int fd = mkstemp(tmp); /* O_EXCL in the same directory: rename stays atomic */
    if (fd < 0) {
        return -1;
    }
    int bad = fchmod(fd, 0644) != 0;
    bad |= write_all(fd, image, size) != 0;
    bad |= fsync(fd) != 0;
    bad |= close(fd) != 0;
    struct stat st;
    if (!bad && lstat(path, &st) == 0 && !S_ISREG(st.st_mode)) {
        errno = EEXIST; /* became a link, FIFO, device ...: not ours to replace */
        bad = 1;
    }
    if (bad || rename(tmp, path) != 0) {
        int e = errno;
        unlink(tmp);
        errno = e;
        return -1;
    }
    int dfd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dfd >= 0) { /* make the rename itself durable */
        fsync(dfd);
        close(dfd);
    }
    return 0;
}
