"""The digital controller's step in compiled code (``crusher_pin/_ext/chain.c``, whose header
``crusher_chain.h`` a real-time loop includes): the same algorithm as
:class:`~crusher_pin.control.chain.DigitalController`, which stays the reference and is tested
against it to 1e-12.

:func:`compiled_step` gives a :class:`CompiledStep` for a digital controller when everything
in it has a compiled twin — a built-in law (CTC, the robust law, ADRC) on its compiled model,
an extended state observer, the precession reference, leg encoders or an ideal sensor, the
controller's own geometry, a bed model with a packed twin or none, the supervisor
(:class:`~crusher_pin.control.chain.supervisor.Supervisor`, compiled in ``supervise.c``) or
none, the bed estimator (:class:`~crusher_pin.control.chain.bed_estimator.BedFactorRLS`) or
none — and None otherwise (then the Python chain runs). Injected faults stay outside: they
change what the step is given (a reading) or what the legs make of its command.
"""

from __future__ import annotations

import numpy as np

from ...errors import ConvergenceError, CrusherError, SingularityError
from ...machine import kinematics

try:
    from ... import _compiled
except ImportError:  # pragma: no cover - built without a C compiler
    _compiled = None

LAW_KINDS = {"ctc": 0, "robust": 1, "adrc": 2}
MAX_DELAY = 64  # crusher_chain.h CHAIN_MAX_DELAY
MAX_STATES = 11  # CHAIN_MAX_STATES
MAX_FACING = 144  # CHAIN_SUP_FACING
MAX_HISTORY = 1024  # CHAIN_SUP_HISTORY: samples of the disturbance estimate a supervisor keeps


def _law(law) -> tuple[int, np.ndarray] | None:
    """(kind, vector) of a built-in law for the compiled step, or None."""
    from ..laws import ADRCController, ComputedTorqueController, RobustController

    if type(law) is ADRCController:
        limit = 0.0 if law.force_limit is None else float(law.force_limit)
        return LAW_KINDS["adrc"], np.array([law.kp, law.kd, limit])
    if type(law) in (ComputedTorqueController, RobustController) and law.compiled:
        vec = np.array(law.law_vector(), dtype=float)
        return int(vec[0]), vec
    return None


def _same_geometry(a: kinematics.LegGeometry, b: kinematics.LegGeometry) -> bool:
    return (np.array_equal(a.base_points, b.base_points)
            and np.array_equal(a.mantle_points, b.mantle_points)
            and a.stroke_min == b.stroke_min and a.stroke_max == b.stroke_max)


class CompiledStep:
    """One compiled controller (a handle of ``crusher_chain.h``) for a digital controller
    ``dc``; :meth:`start` (re)makes it at a start state, :meth:`step` runs one sample."""

    def __init__(self, dc, kind: int, vector: np.ndarray) -> None:
        self.dc, self.kind, self.vector = dc, kind, vector
        self.handle = None
        self.iterations = 0  # the forward kinematics' Newton iterations at the last sample
        self.max_iterations = 0
        self._out = np.zeros(6)
        self._state = tuple(np.zeros(6) for _ in range(4))  # X̂, Ẋ̂, f̂, applied: step fills
        #: the digital controller's supervisor, compiled into the step, or None
        self.supervisor = dc.supervisor
        self._version = 0  # its record's version, as last read
        self._used = np.zeros(6)  # the readings its estimator used (the supervisor's screen)

    def start(self, X0: np.ndarray, Xd0: np.ndarray, hold: bool) -> None:
        """A fresh controller at (X0, Ẋ0) [m, rad, m/s, rad/s]; ``hold``: the delay line at
        the holding force."""
        self.close()
        dc, obs = self.dc, self.dc.observer
        bed = dc.bed
        packed = None if bed is None else bed.packed
        g = dc.geometry
        est = dc.estimator  # the bed's factor or the harmonics, each its own settings
        kinds = {} if est is None else {est.kind: est.compiled_parameters}
        self.handle = _compiled.chain_new(
            dc.rate, self.kind, self.vector, dc.model.compiled_parameters, g.stroke_min,
            g.stroke_max, _trajectory(dc).compiled_parameters, np.ascontiguousarray(dc.offsets),
            dc.sensor.kind == "ideal", dc.delay.delay, np.ascontiguousarray(obs.Phi),
            np.ascontiguousarray(obs.Gamma), np.ascontiguousarray(obs.L),
            np.ascontiguousarray(obs.disturbance_weights), packed, 0.0 if bed is None else float(bed.ramp),
            float(dc.lead), np.array(X0, dtype=float), np.array(Xd0, dtype=float), bool(hold),
            None if self.supervisor is None else self.supervisor.packed(MAX_FACING),
            kinds.get("rls"),
            *((None, None) if dc.css_loop is None else (
                dc.css_loop.compiled_parameters, dc.css_loop.chamber.compiled_parameters)),
            kinds.get("repetitive"))
        self.max_iterations = 0
        self._version = 0

    def step(self, t: float, measured: np.ndarray) -> np.ndarray:
        """The newest command [N] for the readings (or pose) ``measured`` at t [s]; the
        controller's estimates are in :meth:`state`. A refusal raises what the Python chain
        raises (a reading beyond the stroke, no convergence, a singular Jacobian). With a
        supervisor, its record follows into :attr:`supervisor` (its detections of a refused
        sample too)."""
        try:
            self.iterations = _compiled.chain_step(self.handle, float(t),
                                                   np.ascontiguousarray(measured, dtype=float),
                                                   self._out, *self._state)
        except ValueError as exc:
            self._follow()
            self.refuse(str(exc), t, measured)
        if self.supervisor is not None:
            self._follow()
            _compiled.chain_readings(self.handle, self._used)
        self.max_iterations = max(self.max_iterations, self.iterations)
        return self._out.copy()

    def _follow(self) -> None:
        """The supervisor's record read back when it changed."""
        if self.supervisor is not None and self.handle is not None:
            version = _compiled.chain_version(self.handle)
            if version != self._version:
                self._version = version
                self.supervisor.load(_compiled.chain_events(self.handle))

    def sync(self) -> None:
        """The supervisor's whole record read back, its fault-free envelope too (which moves
        without a detection)."""
        if self.supervisor is not None and self.handle is not None:
            self.supervisor.load(_compiled.chain_events(self.handle))

    def refuse(self, text: str | int, t: float, measured: np.ndarray) -> None:
        """Raise what the Python chain raises for the compiled step's refusal ``text`` (or
        its ``crusher_chain.h`` status) of the readings ``measured`` at t [s]."""
        if not isinstance(text, str):
            text = _compiled.chain_message(int(text))
        if "stroke" in text:  # the Python check names the leg and the stroke
            kinematics.check_lengths(self.dc.geometry, measured - self.dc.offsets)
        if "not finite" in text:
            bad = np.flatnonzero(~np.isfinite(np.asarray(measured, dtype=float)))
            if bad.size:
                k = int(bad[0])
                raise CrusherError(f"leg {k + 1} reading = {measured[k]!r} at t = {t:.6g} s is "
                                   f"not a number: no pose from it") from None
        if "kinematics" in text:
            raise ConvergenceError(f"forward kinematics of the readings did not converge "
                                   f"at t = {t:.6g} s") from None
        if "singular" in text:
            raise SingularityError(float("inf"),
                                   self.dc.model.params.condition_limit) from None
        raise CrusherError(text) from None

    def css_state(self) -> tuple[float, float]:
        """(the CSS loop's height offset [m], the CSS it measured [m]) after the last sample."""
        return _compiled.chain_css(self.handle)

    def bed_factor(self) -> float:
        """The bed estimator's factor θ̂ after the last sample (1 without one)."""
        return _compiled.chain_bed_factor(self.handle)

    def readings(self) -> np.ndarray:
        """The leg readings [m] the last sample's estimator used: as given, or as the
        supervisor screened them (a new array; with a supervisor only)."""
        return self._used.copy()

    def state(self):
        """(X̂, Ẋ̂, f̂, the command acting now) after the last sample (new arrays; the step
        fetched them in the same call)."""
        X, Xd, f, applied = self._state
        return X.copy(), Xd.copy(), f.copy(), applied.copy()

    def restore(self, X, Xd, f, applied, command) -> None:
        """What :meth:`state` and :meth:`step` return after samples the compiled engine ran
        with this step's handle (its C state already moved on with them)."""
        for out, v in zip(self._state, (X, Xd, f, applied)):
            out[:] = v
        self._out[:] = command

    def close(self) -> None:
        """Release the compiled controller (safe to call twice)."""
        if self.handle is not None and _compiled is not None:
            _compiled.chain_free(self.handle)
        self.handle = None

    def __del__(self):
        self.close()


def _trajectory(dc):
    """The reference the digital controller ``dc`` tracks before a CSS loop raises it and a
    supervisor reshapes it."""
    if dc.css_loop is not None:
        return dc.css_loop.nominal
    return dc.reference if dc.supervisor is None else dc.supervisor.nominal


def compiled_step(dc) -> CompiledStep | None:
    """A :class:`CompiledStep` for the digital controller ``dc``, or None where the compiled
    chain does not apply (the module docstring)."""
    if _compiled is None or not hasattr(_compiled, "chain_new") or dc.observer is None:
        return None
    law = _law(dc.law)
    ref = getattr(_trajectory(dc), "compiled_parameters", None)
    if law is None or ref is None or dc.model.backend != "c" \
            or not getattr(dc.model, "compiled_twin", True):
        return None
    if dc.sensor.kind not in ("ideal", "encoders") or dc.delay.delay > MAX_DELAY:
        return None
    if dc.observer.size > MAX_STATES or dc.observer.n != 6:
        return None
    if dc.bed is not None and getattr(dc.bed, "packed", None) is None:
        return None
    if not _same_geometry(kinematics.geometry_from_params(dc.model.params), dc.geometry):
        return None
    if dc.css_loop is not None:
        from .css_loop import CSSLoop

        if type(dc.css_loop) is not CSSLoop or len(dc.css_loop.setpoint.times) > 256:
            return None
    if dc.estimator is not None:
        from .bed_estimator import BedFactorRLS, HarmonicCompensator

        if type(dc.estimator) not in (BedFactorRLS, HarmonicCompensator) or dc.bed is None:
            return None
        if dc.estimator.kind == "repetitive" and abs(dc.estimator.lead - dc.lead) > 0:
            return None
    sup = dc.supervisor
    if sup is not None:
        from .supervisor import Supervisor

        if type(sup) is not Supervisor or sup.packed(MAX_FACING) is None \
                or np.ceil(sup.p.before_s * dc.rate) + 2 > MAX_HISTORY:
            return None
    return CompiledStep(dc, *law)
