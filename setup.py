"""Build the optional compiled twins (loop closure, Lagrange model, control laws, material
bed) and put the machine (urdf/: URDF, MJCF, meshes) into the package; metadata lives in
pyproject.toml."""

import shutil
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
MACHINE = ("robotic_crusher.urdf", "robotic_crusher.xml", "robotic_crusher_drake.urdf",
           "README.md", "meshes/mantle.obj",
           "meshes/concave.obj")  # urdf/ as python -m crusher_pin.urdf writes it


class BuildPy(build_py):
    """The pure-Python build, plus urdf/ copied into crusher_pin/data/urdf/ of the build (the
    repository keeps one generated copy, tested against the generator; a wheel carries it)."""

    def run(self):
        super().run()
        target = Path(self.build_lib) / "crusher_pin" / "data" / "urdf"
        for rel in MACHINE:
            src = HERE / "urdf" / rel
            if not src.is_file():
                raise SystemExit(f"crusher-pin: {src} is missing: run python -m crusher_pin.urdf")
            (target / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, target / rel)


class BuildExt(build_ext):
    """Build the optional twins; say so plainly when they cannot be built."""

    def build_extension(self, ext):
        try:
            super().build_extension(ext)
        except Exception as exc:  # noqa: BLE001 - any compiler failure leaves the NumPy path
            bar = "=" * 78
            print(f"{bar}\ncrusher-pin: WARNING: the compiled twins were NOT built ({exc}).\n"
                  f"The NumPy path runs instead: the same numbers, about 45x slower.\n"
                  f"`crusher-pin info` names the backend in use.\n{bar}", file=sys.stderr)
            raise


setup(
    cmdclass={"build_ext": BuildExt, "build_py": BuildPy},
    ext_modules=[
        Extension(
            "crusher_pin._compiled",
            ["crusher_pin/_ext/module.c", "crusher_pin/_ext/closure.c", "crusher_pin/_ext/lagrange.c",
             "crusher_pin/_ext/laws.c", "crusher_pin/_ext/stage.c", "crusher_pin/_ext/bed.c",
             "crusher_pin/_ext/engine.c", "crusher_pin/_ext/chain.c", "crusher_pin/_ext/css.c",
             "crusher_pin/_ext/pychain.c", "crusher_pin/_ext/supervise.c"],
            depends=["crusher_pin/_ext/closure.h", "crusher_pin/_ext/lagrange.h",
                     "crusher_pin/_ext/laws.h", "crusher_pin/_ext/stage.h", "crusher_pin/_ext/bed.h",
                     "crusher_pin/_ext/css.h",
                     "crusher_pin/_ext/engine.h", "crusher_pin/_ext/crusher_chain.h",
                     "crusher_pin/_ext/pychain.h", "crusher_pin/_ext/supervise.h",
                     "crusher_pin/_ext/buffers.h", "crusher_pin/_ext/checks.h"],
            # no errno to set (sqrt inlines) and no trapping floating point (branch-free
            # selects): the bed's ring loops vectorize; the values are IEEE's either way. No
            # contraction of a·b + c into one FMA: the bed's AVX-512 build (which implies FMA)
            # then gives the baseline's bits
            extra_compile_args=["-O3", "-fno-math-errno", "-fno-trapping-math",
                                "-ffp-contract=off"],
            optional=True,  # without a C compiler the NumPy implementation is used
        )
    ]
)
