"""Build the optional compiled twins (loop closure, Lagrange model, control laws, material
bed); metadata lives in pyproject.toml."""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "crusher_pin._compiled",
            ["crusher_pin/_ext/module.c", "crusher_pin/_ext/closure.c", "crusher_pin/_ext/lagrange.c",
             "crusher_pin/_ext/laws.c", "crusher_pin/_ext/stage.c", "crusher_pin/_ext/bed.c",
             "crusher_pin/_ext/engine.c"],
            depends=["crusher_pin/_ext/closure.h", "crusher_pin/_ext/lagrange.h",
                     "crusher_pin/_ext/laws.h", "crusher_pin/_ext/stage.h", "crusher_pin/_ext/bed.h",
                     "crusher_pin/_ext/engine.h"],
            extra_compile_args=["-O2"],
            optional=True,  # without a C compiler the NumPy implementation is used
        )
    ]
)
