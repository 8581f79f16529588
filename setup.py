"""Build of the compiled kernels (everything else is in pyproject.toml).

The C extensions under twin/_native/ are optional for the package (``optional=True``: a
machine without a C compiler still installs, and twin falls back to its numpy kernels, see
twin/native.py), but scripts/test requires them (LAMPRIG_NATIVE=require) so CI notices a
build that silently stopped working.
"""

from setuptools import Extension, setup

# -O3 without -ffast-math: the kernels keep IEEE semantics (inf limits, NaN-free guards, exact
# comparisons) so they agree with the numpy reference to rounding
FLAGS = ["-O3", "-std=c11", "-Wall", "-Wextra", "-fno-math-errno"]

NATIVE = {
    "twin._native.warn": ["twin/_native/warn.c"],
    "twin._native.rays": ["twin/_native/rays.c"],
    "twin._native.shade": ["twin/_native/shade.c"],
    "twin._native.plan": ["twin/_native/plan.c"],
    "twin._native.bounce": ["twin/_native/bounce.c"],
}

setup(
    ext_modules=[
        Extension(name, sources, extra_compile_args=FLAGS, libraries=["m", "dl"], optional=True,
                  depends=["twin/_native/common.h", "twin/_native/warn_kernel.h",
                           "twin/_native/table_kernel.h", "twin/_native/embree_direct.h"])
        for name, sources in NATIVE.items()
    ],
)
