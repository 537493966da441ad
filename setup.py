"""Build the C extension of the compiled hot path; everything else is in pyproject.toml."""

from setuptools import Extension, setup

setup(ext_modules=[
    # drake_fxt/compiled (docs/performance.md): needs a C compiler and the Python headers.
    Extension("drake_fxt.compiled._fxt", sources=["drake_fxt/compiled/_fxt.c"]),
])
