"""Reports built on the runs and the studies: the paper's reproduction (``paper``), the
Pinocchio-Lagrange cross-validation (``crossval``), actuator sizing (``sizing``) and the
crushing case (``crushing``)."""
