/* Helpers shared by the twin's C kernels.
 *
 * The kernels take numpy arrays through the buffer protocol (no numpy headers needed at
 * build time): the Python wrapper in twin/ checks dtype, shape and contiguity, and the C side
 * checks the byte sizes again, so a wrong call raises ValueError instead of reading past an
 * array. Every kernel releases the GIL while it computes, so the callers' thread pools run
 * them on both cores.
 */
#ifndef TWIN_NATIVE_COMMON_H
#define TWIN_NATIVE_COMMON_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stddef.h>

/* 1 if the buffer holds at least n items of `item` bytes, else set ValueError and 0 */
static inline int twin_need(const Py_buffer *b, Py_ssize_t n, Py_ssize_t item,
                            const char *what)
{
    if (n < 0 || b->len < n * item) {
        PyErr_Format(PyExc_ValueError, "%s: buffer of %zd bytes, need %zd", what, b->len,
                     n * item);
        return 0;
    }
    return 1;
}

#endif
