"""An FMU driven from Python through FMPy (the ``[fmu]`` extra): :class:`FmuRunner` loads one
co-simulation FMU once and runs instances of it by variable name, every FMI error turned into
one :class:`~crusher_pin.CrusherError` carrying the FMU's own logged message.

It is what the Python master loops use (the ``fmu`` engine of :func:`~crusher_pin.simulate`,
``validation/fmu_crosscheck.py``, ``examples/09_fmu.py``); a Simulink or Modelica user's tool
does the same through its FMU import.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from ..errors import CrusherError

FMPY_MISSING = ("FMPy is not installed: driving an FMU from Python needs the extra (pip install "
                "\"crusher-pin[fmu]\"; from a clone pip install -e \".[fmu]\")")


def import_fmpy():
    """(fmpy, fmpy.fmi2), or a :class:`CrusherError` saying how to install FMPy."""
    try:
        import fmpy
        import fmpy.fmi2 as fmi2
    except ImportError:
        raise CrusherError(FMPY_MISSING) from None
    return fmpy, fmi2


class FmuRunner:
    """One FMU (a .fmu file) loaded once: :meth:`start` instantiates it (freeing the last
    instance), sets ``parameters`` by name before initialization and initializes it at
    ``start_time`` [s]; :meth:`set`, :meth:`get`, :meth:`step` by name; :meth:`close`."""

    def __init__(self, path: str | Path, name: str = "crusher") -> None:
        fmpy, fmi2 = import_fmpy()
        self.path = Path(path)
        if not self.path.is_file():
            raise CrusherError(f"FMU {self.path}: no such file")
        try:
            self.md = fmpy.read_model_description(str(self.path))
        except Exception as exc:  # noqa: BLE001 - FMPy raises plain exceptions
            raise CrusherError(f"FMU {self.path}: its model description cannot be read: "
                               f"{exc}") from None
        if self.md.coSimulation is None:
            raise CrusherError(f"FMU {self.path} is not a co-simulation FMU")
        self.variables = {v.name: v for v in self.md.modelVariables}
        self._dir = fmpy.extract(str(self.path))
        self.messages: list[str] = []
        self.version = 3 if str(self.md.fmiVersion).startswith("3") else 2
        self._calloc, self._free = fmpy.calloc, fmpy.free
        #: blocks the FMU holds from the environment's allocator now (0 after a free; FMI 3.0
        #: has no allocator callbacks: always 0 there)
        self.blocks = 0
        ident = self.md.coSimulation.modelIdentifier
        if self.version == 3:
            import fmpy.fmi3 as fmi3

            self.slave = fmi3.FMU3Slave(guid=self.md.guid, unzipDirectory=self._dir,
                                        modelIdentifier=ident, instanceName=name)
        else:
            cb = fmi2.fmi2CallbackFunctions()
            cb.logger = fmi2.fmi2CallbackLoggerTYPE(self._log)
            cb.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(self._allocate)
            cb.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(self._release)
            # no FMPy logger proxy: it keeps one callback for the process, and a second
            # runner's would take this one's messages (ours come formatted, with no directive)
            self._callbacks = cb
            self.slave = fmi2.FMU2Slave(guid=self.md.guid, unzipDirectory=self._dir,
                                        modelIdentifier=ident, instanceName=name)
        self.live = False
        self.time = 0.0
        dll = self.slave.dll  # the hot calls straight to the library, status checked here
        p = "fmi3" if self.version == 3 else "fmi2"
        self._get = getattr(dll, f"{p}GetFloat64" if self.version == 3 else f"{p}GetReal")
        self._set = getattr(dll, f"{p}SetFloat64" if self.version == 3 else f"{p}SetReal")
        self._step = getattr(dll, f"{p}DoStep")
        extra = [ctypes.c_size_t] if self.version == 3 else []  # FMI 3.0's nValues
        for f in (self._get, self._set):
            f.restype = ctypes.c_int
            f.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t,
                          ctypes.POINTER(ctypes.c_double), *extra]
        self._step.restype = ctypes.c_int
        if self.version == 3:
            flag = ctypes.POINTER(ctypes.c_bool)
            self._step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                                   ctypes.c_bool, flag, flag, flag,
                                   ctypes.POINTER(ctypes.c_double)]
            self._flags = [ctypes.c_bool() for _ in range(3)]
            self._last = ctypes.c_double()
        else:
            self._step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                                   ctypes.c_int]

    def _allocate(self, n: int, size: int):
        p = self._calloc(n, size)
        if p:
            self.blocks += 1
        return p

    def _release(self, p) -> None:
        if p:
            self.blocks -= 1
            self._free(p)

    def _log(self, env, instance, status, category, message) -> None:
        text = message.decode("utf-8", "replace") if message else ""
        self.messages.append(text)
        del self.messages[:-20]

    def _log3(self, env, status, category, message) -> None:
        self._log(env, None, status, category, message)

    def refs(self, names) -> Slot:
        """A :class:`Slot` of the Reals ``names`` (one :class:`CrusherError` naming an
        unknown one) for :meth:`get` and :meth:`set`."""
        out = []
        for n in names:
            v = self.variables.get(n)
            if v is None:
                raise CrusherError(f"FMU {self.path.name} has no variable {n!r}")
            out.append(v.valueReference)
        return Slot(out)

    def _call(self, what: str, fn, *args):
        try:
            return fn(*args)
        except Exception as exc:  # noqa: BLE001 - fmpy's FMICallException and ctypes errors
            said = self.messages[-1] if self.messages else str(exc)
            raise CrusherError(f"FMU {self.path.name}: {what} failed: {said}") from None

    def start(self, parameters: dict | None = None, start_time: float = 0.0) -> None:
        """A fresh instance initialized at ``start_time`` with ``parameters`` {name: value}."""
        self.close()
        self.messages.clear()
        s = self.slave
        if self.version == 3:
            self._call("instantiate", s.instantiate, False, False, False, False, self._log3)
            self.live = True
            self._call("enterInitializationMode", s.enterInitializationMode, None,
                       float(start_time))
            set_int, set_real = s.setInt32, s.setFloat64
        else:
            self._call("instantiate", s.instantiate, False, self._callbacks, False)
            self.live = True
            self._call("setupExperiment", s.setupExperiment, None, float(start_time))
            self._call("enterInitializationMode", s.enterInitializationMode)
            set_int, set_real = s.setInteger, s.setReal
        for name, value in (parameters or {}).items():
            v = self.variables.get(name)
            if v is None:
                raise CrusherError(f"FMU {self.path.name} has no variable {name!r}")
            if v.type in ("Integer", "Int32"):
                self._call(f"setting {name}", set_int, [v.valueReference], [int(value)])
            else:
                self._call(f"setting {name}", set_real, [v.valueReference], [float(value)])
        self._call("exitInitializationMode", s.exitInitializationMode)
        self.time = float(start_time)

    def _raise(self, what: str) -> None:
        said = self.messages[-1] if self.messages else "no message logged"
        raise CrusherError(f"FMU {self.path.name}: {what} failed: {said}")

    def set(self, slot: Slot, values) -> None:
        """The Reals of ``slot`` (the FMI call itself, no copies beyond the slot's buffer)."""
        slot.values[:] = values
        if self._set(self.slave.component, slot.vr, slot.n, slot.buf,
                     *((slot.n,) if self.version == 3 else ())) != 0:
            self._raise("setReal")

    def get(self, slot: Slot) -> np.ndarray:
        """The Reals of ``slot`` (a new array)."""
        if self._get(self.slave.component, slot.vr, slot.n, slot.buf,
                     *((slot.n,) if self.version == 3 else ())) != 0:
            self._raise("getReal")
        return slot.values.copy()

    def get_integer(self, name: str) -> int:
        """An Integer by name."""
        get = self.slave.getInt32 if self.version == 3 else self.slave.getInteger
        return int(self._call("getInteger", get, [self.variables[name].valueReference])[0])

    def step(self, t: float, h: float) -> None:
        """One communication step of h [s] from t [s]."""
        if self.version == 3:
            f = self._flags
            status = self._step(self.slave.component, t, h, True, ctypes.byref(f[0]),
                                ctypes.byref(f[1]), ctypes.byref(f[2]), ctypes.byref(self._last))
        else:
            status = self._step(self.slave.component, t, h, 1)
        if status != 0:
            self._raise(f"doStep at t = {t:.6g} s")
        self.time = t + h

    def close(self) -> None:
        """Terminate and free the instance (the library stays loaded)."""
        if self.live:
            p = "fmi3" if self.version == 3 else "fmi2"
            try:
                getattr(self.slave, f"{p}Terminate")(self.slave.component)
            except Exception:  # noqa: BLE001, S110 - not initialized, or failed: free it anyway
                pass
            getattr(self.slave, f"{p}FreeInstance")(self.slave.component)
            self.live = False

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001, S110 - at interpreter exit
            pass


class Slot:
    """Value references of some Reals and a buffer for them (what :meth:`FmuRunner.get` and
    :meth:`FmuRunner.set` pass to the FMU without building arrays at every call)."""

    def __init__(self, refs: list[int]) -> None:
        self.refs = list(refs)
        self.n = len(self.refs)
        self.vr = (ctypes.c_uint * self.n)(*self.refs)
        self.buf = (ctypes.c_double * self.n)()
        self.values = np.ctypeslib.as_array(self.buf)
