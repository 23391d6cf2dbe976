"""Build the compiled step kernels; everything else is configured in pyproject.toml."""

import sys

import numpy
from setuptools import Extension, setup

GCC_STYLE_FLAGS = ["-O2", "-std=c99", "-Wall", "-Wextra", "-Wno-unused-parameter"]

setup(
    ext_modules=[
        Extension(
            "clikqp.kernels._compiled",
            ["src/clikqp/kernels/_compiled.c"],
            # numpy's C API reads an argument's data, shape and strides without the buffer
            # protocol's per-call format string (a third of a small kernel's cost).
            include_dirs=[numpy.get_include()],
            extra_compile_args=[] if sys.platform == "win32" else GCC_STYLE_FLAGS,
            # Without a C compiler the install still succeeds: clikqp then runs the numpy
            # reference kernels and says so with a warning at import.
            optional=True,
        )
    ]
)
