"""Where the machine's files are: the URDF, its MJCF twin and their meshes.

An installed package carries them as package data (``crusher_pin/data/urdf/``, copied from
the repository's ``urdf/`` when the wheel is built); a checkout or an editable install reads
the repository's ``urdf/``, the generated copy that ``python -m crusher_pin.urdf --check``
and the tests hold to the generator.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

URDF_NAME = "robotic_crusher.urdf"
MJCF_NAME = "robotic_crusher.xml"
#: the repository's generated copy (present in a checkout, absent from an installed wheel)
REPO_DIR = Path(__file__).resolve().parents[2] / "urdf"


def packaged_dir() -> Path | None:
    """``crusher_pin/data/urdf`` of an installed package, or None when it is not there."""
    root = resources.files("crusher_pin") / "data" / "urdf"
    path = Path(str(root))
    return path if (path / URDF_NAME).is_file() else None


def is_checkout() -> bool:
    """True when this package runs from a repository checkout (its urdf/ beside it)."""
    return (REPO_DIR / URDF_NAME).is_file() and (REPO_DIR.parent / "pyproject.toml").is_file()


def machine_dir() -> Path:
    """The folder holding the URDF, the MJCF and ``meshes/``: the checkout's ``urdf/`` when
    running from one, else the installed package data."""
    if is_checkout():
        return REPO_DIR
    packaged = packaged_dir()
    return packaged if packaged is not None else REPO_DIR
