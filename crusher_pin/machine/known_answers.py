"""Known answers at the home pose (docs/lagrange.md, Coordinates), shared by the tests and validation scripts.

Each value was derived by hand from the published parameters and the CHOSEN
hinge geometry; the tolerance says to how many digits it was stated.
"""

HOME_LEG_LENGTH = 0.354673  # [m] every leg at home, ±5e-7
#: [deg] every leg from vertical at home; the specification truncates 39.435, so ±1e-2
HOME_LEG_TILT_DEG = 39.43
HOME_STATIC_FORCE = 392.43  # [N] each actuator holding the crusher at rest at home, ±5e-3
HOME_STATIC_FORCE_MANTLE_ONLY = 385.28  # [N] the same with massless legs, ±5e-3
HOME_MASS_DIAGONAL = (184.25, 184.25, 184.18, 5.500, 5.500, 5.263)  # [kg, kg·m²] diag M(X0)
HOME_MASS_DIAGONAL_DIGITS = (5e-3, 5e-3, 5e-3, 5e-4, 5e-4, 5e-4)  # stated precision of each
