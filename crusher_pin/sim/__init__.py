"""The run: configuration, integrators, the closed loop, the plants (Pinocchio, held forces,
MuJoCo), :func:`simulate` and its :class:`SimulationResult`. Uses the machine, control and
loads; used by the studies, the viewer, the reports and the command line."""
