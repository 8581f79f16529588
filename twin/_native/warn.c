/* Warn kernel in C (placeholder module until the kernel lands; see twin/native.py). */
#include "common.h"

static PyMethodDef methods[] = {{NULL, NULL, 0, NULL}};
static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "warn", NULL, -1, methods,
                                    NULL, NULL, NULL, NULL};
PyMODINIT_FUNC PyInit_warn(void) { return PyModule_Create(&module); }
