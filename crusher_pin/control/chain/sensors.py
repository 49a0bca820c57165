"""What the controller can measure: the exact state, or the legs' linear encoders.

A real Stewart-type machine measures its six actuator lengths, not the mantle pose. An
:class:`EncoderSensor` reading of leg i is round(l_i / r)·r + n_i, r the resolution [m] and
n_i white noise N(0, σ²) [m] from a seeded generator (docs/adrc.md, "Sensing").
"""

from __future__ import annotations

import numbers

import numpy as np

from ...errors import ConfigurationError


class IdealSensor:
    """The exact pose and rate (X, Ẋ) of the plant: today's idealised controller."""

    kind = "ideal"

    def reset(self) -> None:
        """Nothing to reset."""

    def read(self, X: np.ndarray, Xd: np.ndarray, lengths: np.ndarray):
        """(X, Ẋ) as they are; no leg readings (None)."""
        return X, Xd, None


class EncoderSensor:
    """Six leg-length encoders of ``resolution`` [m] with white noise ``noise`` [m] (σ) and
    constant zero ``offsets`` [m] (6,): leg i reads round((l_i + offset_i) / r)·r + n_i (the
    machine's offsets; a controller subtracts the ones it believes)."""

    kind = "encoders"

    def __init__(self, resolution: float = 1e-6, noise: float = 0.0, seed: int = 0,
                 offsets=None) -> None:
        if not (np.isfinite(resolution) and resolution > 0):
            raise ConfigurationError(f"encoder_resolution = {resolution!r} m must be finite "
                                     f"and > 0")
        if not (np.isfinite(noise) and noise >= 0):
            raise ConfigurationError(f"encoder_noise = {noise!r} m must be finite and >= 0")
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
            raise ConfigurationError(f"noise_seed = {seed!r} must be an integer >= 0")
        self.resolution, self.noise, self.seed = float(resolution), float(noise), int(seed)
        self.offsets = np.zeros(6) if offsets is None else np.asarray(offsets, dtype=float)
        if self.offsets.shape != (6,) or not np.all(np.isfinite(self.offsets)):
            raise ConfigurationError(f"encoder offsets must be six finite values [m], got "
                                     f"{np.asarray(offsets).tolist()}")
        self.reset()

    def reset(self) -> None:
        """Restart the noise sequence from the seed."""
        self._rng = np.random.default_rng(self.seed)

    def quantise(self, lengths: np.ndarray) -> np.ndarray:
        """The noise-free readings round((l + offset) / r)·r [m]."""
        scaled = (np.asarray(lengths, dtype=float) + self.offsets) / self.resolution
        return np.rint(scaled, out=scaled) * self.resolution  # = np.round: half to even

    def read(self, X: np.ndarray, Xd: np.ndarray, lengths: np.ndarray):
        """(None, None, readings (6,) [m]): the pose is not measured, the legs are."""
        l = self.quantise(lengths)
        if self.noise > 0:
            l = l + self._rng.normal(0.0, self.noise, l.shape)
        return None, None, l
