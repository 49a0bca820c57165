"""The FMUs' variables, one table each: what the model description lists and what the C code
indexes (``vars.h``), written from the same :class:`Table` so the two cannot differ.

Each variable has a value reference (its index among the FMU's Reals or Integers), a kind
(``parameter``: set before initialization; ``input``; ``output``; ``calculated``: fixed by the
export, read only), a unit, a description and a start value. Variables that the C code reads as
a block (the six leg forces, the 48 numbers of the Lagrange model) are consecutive, and the
table names each block's first value reference (:attr:`Table.blocks`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigurationError

KINDS = ("parameter", "input", "output", "calculated")
POSE = ("x", "y", "z", "alpha", "beta", "gamma")
POSE_UNITS = ("m", "m", "m", "rad", "rad", "rad")
RATE_UNITS = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s")
WRENCH_UNITS = ("N", "N", "N", "N.m", "N.m", "N.m")


@dataclass(frozen=True)
class Variable:
    """One FMU variable: ``type`` "Real" or "Integer", ``kind`` one of :data:`KINDS`."""

    name: str
    type: str
    kind: str
    start: float
    unit: str = ""
    description: str = ""


@dataclass
class Table:
    """The variables of one FMU in value-reference order per type, and the C blocks."""

    reals: list = field(default_factory=list)
    integers: list = field(default_factory=list)
    blocks: dict = field(default_factory=dict)  # C macro -> (type, first value reference)

    def add(self, block: str | None, names, kind: str, starts, units, descriptions,
            type_: str = "Real") -> None:
        """Consecutive variables; ``block`` names the first one's value reference for C."""
        if kind not in KINDS:
            raise ValueError(kind)
        names = list(names)
        starts = np.broadcast_to(np.asarray(starts, dtype=float), (len(names),))
        units = [units] * len(names) if isinstance(units, str) else list(units)
        descriptions = ([descriptions] * len(names) if isinstance(descriptions, str)
                        else list(descriptions))
        into = self.reals if type_ == "Real" else self.integers
        if block is not None:
            self.blocks[block] = (type_, len(into))
        for n, s, u, d in zip(names, starts, units, descriptions):
            if not np.isfinite(s):
                raise ConfigurationError(f"FMU variable {n}: start value {s!r} is not finite")
            into.append(Variable(n, type_, kind, float(s), u, d))

    def check(self) -> None:
        """Names unique (the model description requires it)."""
        names = [v.name for v in self.reals + self.integers]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise AssertionError(f"duplicate FMU variable names: {dup}")


def model_block(table: Table, block: str, compiled: np.ndarray, whose: str) -> None:
    """The 48 numbers of a Lagrange model (``crusher_pin/_ext/lagrange.h``) as parameters:
    the base hinges b_i, the mantle hinges a_i and the mantle's centre of mass (mantle frame),
    the mantle's mass and principal inertia, each leg's cylinder and rod point masses and
    their distances from the hinges, gravity."""
    compiled = np.asarray(compiled, dtype=float)
    if compiled.shape != (48,):
        raise ValueError("a Lagrange model has 48 parameters")
    names, units, desc = [], [], []
    for i in range(1, 7):
        for ax in "xyz":
            names.append(f"b{i}_{ax}")
            units.append("m")
            desc.append(f"{whose} base hinge {i}, {ax} (base frame)")
    for i in range(1, 7):
        for ax in "xyz":
            names.append(f"a{i}_{ax}")
            units.append("m")
            desc.append(f"{whose} mantle hinge {i}, {ax} (mantle frame)")
    for ax in "xyz":
        names.append(f"com_{ax}")
        units.append("m")
        desc.append(f"{whose} mantle centre of mass, {ax} (mantle frame)")
    names += ["mantle_mass", "Ixx", "Iyy", "Izz", "m1", "s1", "m2", "s2", "g"]
    units += ["kg", "kg.m2", "kg.m2", "kg.m2", "kg", "m", "kg", "m", "m/s2"]
    desc += [f"{whose} mantle mass", f"{whose} mantle principal inertia about x (mantle frame)",
             f"{whose} mantle principal inertia about y", f"{whose} mantle principal inertia "
             f"about z", f"{whose} cylinder point mass of each leg",
             "its distance from the base hinge along the leg",
             f"{whose} rod point mass of each leg", "its distance from the mantle hinge",
             "gravity (along -z of the base frame)"]
    table.add(block, names, "parameter", compiled, units, desc)


def pose_names(prefix: str = "", suffix: str = "") -> list[str]:
    """x, y, z, alpha, beta, gamma with a prefix and a suffix."""
    return [f"{prefix}{n}{suffix}" for n in POSE]
