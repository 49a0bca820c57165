"""Names a study's spec and its worker tasks share: the six coordinates of an error and the
plant's scalar parameters (below both :mod:`.spec` and :mod:`.task`)."""

DOFS = ("x", "y", "z", "alpha", "beta", "gamma")
#: plant-side names: scalar parameters of the real machine (factors and errors of it are in
#: :data:`crusher_pin.study.spec.PLANT_DERIVED`)
PLANT_SCALARS = ("mantle_mass", "mantle_com_height", "cylinder_mass", "cylinder_com", "rod_mass",
                 "rod_com", "gravity", "effort_limit")
