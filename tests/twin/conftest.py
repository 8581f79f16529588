"""Every test under tests/twin runs on both kernels of twin.direct: the compiled one
(twin/_native/warn.c) and the numpy one it replaces (the reference path)."""

import twin.direct as kernel
from tests.native_paths import both_paths

#: "c" or "numpy": which kernel unit_contributions runs for this module's tests
kernel_path = both_paths(kernel, "kernel_path", "twin._native.warn")
