/* The host port's EEPROM file (--eeprom PATH): the image persisted between runs.
 *
 * PATH must be a regular file, or not exist yet in an existing directory (a
 * blank EEPROM). A symbolic link, a FIFO, a device node, a directory or a
 * socket is refused, never opened for writing and never replaced: the file is
 * opened with O_NOFOLLOW | O_NONBLOCK (a FIFO cannot hang start-up) and checked
 * with fstat. A save writes a temporary file in the same directory (mkstemp),
 * syncs it, checks again that PATH is still a regular file or absent, and
 * renames the temporary file over it, so PATH holds the old image or the new
 * one, whole. */
#ifndef LAMPNODE_HOST_EEPROM_FILE_H
#define LAMPNODE_HOST_EEPROM_FILE_H

#include <stddef.h>
#include <stdint.h>

/* Check PATH and read up to `size` bytes of it into image (a short or missing
 * file leaves the rest as it was: blank). Returns 0, or -1 with a one-line
 * reason (no path, no newline) in why. */
int host_eeprom_load(const char *path, uint8_t *image, size_t size, char *why, size_t why_len);

/* Replace PATH's contents by image, atomically. Returns 0, or -1 (nothing
 * replaced) with errno set. */
int host_eeprom_save(const char *path, const uint8_t *image, size_t size);

#endif
