"""A run's machine and digital controller as FMUs (``crusher-pin export --format fmu``): the
parts of a :class:`~crusher_pin.SimulationConfig` built as :func:`~crusher_pin.simulate` builds
them (:class:`~crusher_pin.sim.setup.RunParts`), then written by :mod:`crusher_pin.fmu`.

The plant FMU carries the machine of the run's parameter file and, when it has a compiled
twin, the material bed of its operating point (off unless ``bed_scale`` is set; the paper's
disturbance likewise with ``disturbance_scale``). The controller FMU is the run's digital
controller: it needs a control rate and leg encoders.
"""

from __future__ import annotations

from pathlib import Path

from .. import io
from ..errors import ConfigurationError
from ..fmu import (
    CONTROLLER,
    PLANT,
    compiler,
    controller_table,
    export_controller,
    export_plant,
    plant_table,
)
from .setup import RunParts, resolve_config

#: what the export takes when the configuration does not say (the issue's co-simulation)
DEFAULTS = {"controller": "adrc", "scenario": "disturbed", "control_rate": 2000.0,
            "control_delay": 1, "sensing": "encoders", "duration": 3.0}


def export_fmus(out: str | Path, config=None, crusher=None, model_params=None,
                fmi_version: int = 2, **settings) -> list[Path]:
    """``out/crusher_plant.fmu`` and ``out/crusher_controller.fmu`` of the run ``config``
    (a TOML file or a :class:`~crusher_pin.SimulationConfig`; ``settings`` override it;
    unset, :data:`DEFAULTS`) on ``crusher`` (default: the repository's machine); the
    controller believes ``model_params`` (default: the plant's); FMI ``fmi_version`` 2 (2.0) or
    3 (3.0). Everything is checked before anything is written: the compiler, the
    configuration, the folder."""
    from ..machine.model import load

    if fmi_version not in (2, 3):
        raise ConfigurationError(f"fmi_version = {fmi_version!r}: FMI 2 or 3")
    compiler()
    given = {} if config is not None else dict(DEFAULTS)
    given.update(settings)
    cfg = resolve_config(config, **given)
    if cfg.control_rate is None or cfg.sensing != "encoders":
        raise ConfigurationError("the controller FMU is a digital controller reading leg "
                                 "encoders: give control_rate and sensing = 'encoders'")
    if cfg.drive not in (None, "ideal"):
        raise ConfigurationError(f"drive = {cfg.drive!r}: the plant FMU is the rigid machine "
                                 f"with ideal force sources")
    c = crusher or load(with_visuals=False)
    if getattr(c, "elastic", None) is not None:
        raise ConfigurationError("the plant FMU is the rigid machine: this parameter file has "
                                 "an [elasticity] table")
    parts = RunParts.from_config(cfg, c, model_params)
    bed = None
    if c.params.bed is not None and c.params.chamber is not None:
        from ..loads import MaterialLoad  # the machine's bed at scale 1, for this gyration

        bed = MaterialLoad.for_trajectory(c.params.chamber, c.params.bed, parts.trajectory)
        if getattr(bed, "packed", None) is None:
            bed = None  # no compiled twin of the bed: the plant FMU has none
    hold = cfg.soft_start > 0
    plant_table(c.params, parts.trajectory, bed, parts.X0, parts.V0)  # both refused before
    controller_table(parts.digital, parts.X0, parts.V0, hold)  # anything is written
    folder = io.output_folder(out)
    plant = export_plant(folder / f"{PLANT}.fmu", c.params, parts.trajectory, bed,
                         parts.X0, parts.V0, stop=cfg.duration, version=fmi_version)
    try:
        controller = export_controller(folder / f"{CONTROLLER}.fmu", parts.digital, parts.X0,
                                       parts.V0, hold=hold, stop=cfg.duration,
                                       version=fmi_version)
    except BaseException:
        plant.unlink(missing_ok=True)  # the pair or nothing
        raise
    return [plant, controller]
