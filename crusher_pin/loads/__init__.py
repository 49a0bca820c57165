"""Loads on the mantle beyond the paper's disturbance: the material bed in the crushing
chamber (the ``crushing`` scenario). The chamber's liners and the bed's coefficients are the
machine's (:mod:`crusher_pin.machine.chamber`). See ``docs/crushing.md``."""

from .material import MaterialLoad

__all__ = ["MaterialLoad"]
