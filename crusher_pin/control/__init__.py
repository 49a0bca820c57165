"""Control: the reference motion (``trajectory``), the laws on task coordinates (``laws``:
CTC, robust, ADRC) and the digital signal chain a real controller runs (``chain``: sensors,
observer, delay, actuators). Built on :mod:`crusher_pin.machine` only."""
