"""Build the compiled step kernels; everything else is configured in pyproject.toml."""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "clikqp.kernels._compiled",
            ["src/clikqp/kernels/_compiled.c"],
            extra_compile_args=["-O2", "-std=c99", "-Wall", "-Wextra", "-Wno-unused-parameter"],
            # Without a C compiler the install still succeeds: clikqp then runs the numpy
            # reference kernels and says so with a warning at import.
            optional=True,
        )
    ]
)
