"""What the examples share: short settings when the test suite runs them."""

import os

#: CRUSHER_PIN_EXAMPLES_SHORT=1 (the test suite) runs every example in a few seconds
SHORT = os.environ.get("CRUSHER_PIN_EXAMPLES_SHORT") == "1"


def duration(full: float, short: float = 1.2) -> float:
    """A run's length [s]: ``full``, or ``short`` under the test suite."""
    return short if SHORT else full
