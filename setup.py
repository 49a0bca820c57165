"""Build the optional compiled twin of the Lagrange model; metadata lives in pyproject.toml."""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "crusher_pin._fastlagrange",
            ["crusher_pin/_ext/fastlagrange.c"],
            extra_compile_args=["-O2"],
            optional=True,  # without a C compiler the NumPy implementation is used
        )
    ]
)
