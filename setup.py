"""Build the optional compiled twins (loop closure, Lagrange model, control laws, material
bed); metadata lives in pyproject.toml."""

import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext


class BuildExt(build_ext):
    """Build the optional twins; say so plainly when they cannot be built."""

    def build_extension(self, ext):
        try:
            super().build_extension(ext)
        except Exception as exc:  # noqa: BLE001 - any compiler failure leaves the NumPy path
            print(f"crusher-pin: the compiled twins were NOT built ({exc}); the NumPy path "
                  f"runs, same numbers, about 45x slower", file=sys.stderr)
            raise


setup(
    cmdclass={"build_ext": BuildExt},
    ext_modules=[
        Extension(
            "crusher_pin._compiled",
            ["crusher_pin/_ext/module.c", "crusher_pin/_ext/closure.c", "crusher_pin/_ext/lagrange.c",
             "crusher_pin/_ext/laws.c", "crusher_pin/_ext/stage.c", "crusher_pin/_ext/bed.c",
             "crusher_pin/_ext/engine.c"],
            depends=["crusher_pin/_ext/closure.h", "crusher_pin/_ext/lagrange.h",
                     "crusher_pin/_ext/laws.h", "crusher_pin/_ext/stage.h", "crusher_pin/_ext/bed.h",
                     "crusher_pin/_ext/engine.h",
                     "crusher_pin/_ext/buffers.h", "crusher_pin/_ext/checks.h"],
            extra_compile_args=["-O3"],
            optional=True,  # without a C compiler the NumPy implementation is used
        )
    ]
)
