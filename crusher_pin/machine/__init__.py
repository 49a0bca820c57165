"""The machine: its parameters (SI, one file), rotations, the URDF and MJCF it is written as,
the chamber's liners, kinematics, the Pinocchio model of the closed chain (``Crusher``) and
the paper's Lagrange model. The lowest layer: it imports nothing of the package above it."""
