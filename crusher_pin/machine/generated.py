"""Every file the generator writes into ``urdf/``: the URDF, its MJCF twin, its Drake form and
their meshes (above the three writers, so none imports another for the list)."""

from __future__ import annotations

from pathlib import Path

from .drake import DRAKE_NAME, generate_drake_urdf
from .files import URDF_NAME
from .mjcf import MJCF_NAME, generate_mjcf
from .model_text import meshes
from .parameters import CrusherParameters, default_parameters
from .urdf import generate_urdf


def generated_files(params: CrusherParameters | None = None) -> dict[str, str]:
    """Relative path -> text of every file the generator writes into ``urdf/``: the URDF, its
    MuJoCo twin (:mod:`crusher_pin.machine.mjcf`), its Drake form
    (:mod:`crusher_pin.machine.drake`) and their meshes."""
    params = params or default_parameters()
    files = {URDF_NAME: generate_urdf(params), MJCF_NAME: generate_mjcf(params),
             DRAKE_NAME: generate_drake_urdf(params)}
    files.update({f"meshes/{k}": v for k, v in meshes(params).items()})
    return files


def write(directory: Path, params: CrusherParameters | None = None) -> list[Path]:
    """Write the URDF and its meshes into ``directory`` atomically; return the paths."""
    written = []
    for rel, text in generated_files(params).items():
        path = directory / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(text)
        tmp.replace(path)
        written.append(path)
    return written


def stale_files(directory: Path, params: CrusherParameters | None = None) -> list[str]:
    """Relative paths in ``directory`` that differ from what the generator writes."""
    stale = []
    for rel, text in generated_files(params).items():
        path = directory / rel
        if not path.is_file() or path.read_text() != text:
            stale.append(rel)
    return stale
