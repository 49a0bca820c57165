"""The compiled twins' Python boundary: every function, every array argument, given what a
user could pass by mistake (wrong dtype, size, layout, an object array, bytes, None), raises
a Python exception and never crashes the interpreter. The calls run in one subprocess (a
signal there fails the test and names the last case started)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from crusher_pin.sim.tree import _compiled

pytestmark = pytest.mark.skipif(_compiled is None, reason="built without the C twins")

SCRIPT = textwrap.dedent(r'''
    import sys
    import numpy as np
    import crusher_pin as cp
    from crusher_pin import _compiled as C
    from crusher_pin.loads import MaterialLoad
    from crusher_pin.sim.simulation import reference_and_controller, resolve_config

    c = cp.load(with_visuals=False)
    cfg = resolve_config(None)
    traj, robust = reference_and_controller(cfg, c)
    _, ctc = reference_and_controller(resolve_config(None, controller="ctc"), c)
    geom, par = c.closure_geometry, robust.model.compiled_parameters
    law_r, law_c, tr = robust.law_vector(), ctc.law_vector(), traj.compiled_parameters
    bed = MaterialLoad.for_trajectory(c.params.chamber, c.params.bed, traj).packed
    X, Xd, Xdd = traj(0.3)
    ref = np.concatenate([X, Xd, Xdd])
    y = np.concatenate([c.configuration(X), np.zeros(6)])
    z = np.zeros
    kernel = C.Kernel(geom, par, law_r, tr)
    from crusher_pin.sim.closed_loop import ClosedLoop
    from crusher_pin.sim.integrators import TABLEAUX
    loop = ClosedLoop(c, robust, traj)
    tab = TABLEAUX["imex3"]
    state = tuple(z(n) for n in (31, 31, 31, 36, 6, 6))
    state[0][:] = y
    engine = loop.compiled_engine(tab, tab.AE[-1] - tab.bE_hat, state)
    assert engine.start(0.0)
    engine.held_reset(0.0, 5e-4, 1e-3, 1e-7)

    # (name, function, arguments): arrays are the ones a bad variant replaces; OPTIONAL: the
    # arguments that may be None
    CALLS = [
        ("terms", C.terms, [par, X, Xd, None, z(36), z(6), z(6), z(36)]),
        ("linearize", C.linearize, [par, law_r, X, Xd, ref, z(6), z(36), z(36)]),
        ("solve_feedback", C.solve_feedback, [par, law_r, X, ref, np.eye(6).ravel(), 1e-3,
                                              z(6), Xd.copy(), z(6)]),
        ("closure", C.closure, [geom, X[:3], np.eye(3).ravel(), z(3), z(3), z(18), z(18)]),
        ("loop_drift", C.loop_drift, [geom, z(18), X[:3], np.eye(3).ravel()]),
        ("wrench", C.wrench, [np.eye(3).ravel(), X[3:], z(6), z(6)]),
        ("precession", C.precession, [tr, 0.1, z(18)]),
        ("readout", C.readout, [y, z(6), z(9), z(6)]),
        ("close_loops", C.close_loops, [geom, y[:25], z(25)]),
        ("bed_load", C.bed_load, [bed, X, Xd, z(6), None]),
        ("closed_side", C.closed_side, [c.params.chamber.compiled_parameters,
                                        np.concatenate([X, X]), z(2)]),
        ("Kernel", C.Kernel, [geom, par, law_r, tr]),
        ("Kernel.evaluate", kernel.evaluate, [ref, y, z(6), z(24), z(25), z(6), z(6), z(9)]),
        ("Kernel.implicit", kernel.implicit, [ref, y, 1e-3, np.eye(6).ravel(), Xd.copy(), z(31),
                                              z(6), z(24), z(25), z(6), z(9)]),
        ("Engine.advance_to", engine.advance_to, [0.001, 1e-3, 1e-7, 5e-3, 0.9, 2.0, 0.2, z(31),
                                                  z(6), z(49)]),
        ("Engine.held_advance", engine.held_advance, [0.002, 0.0, z(6), z(6), -1.0, -1.0,
                                                      z(31)]),
        ("Engine.digital_reset", engine.digital_reset, [1, 2, -1.0, -1.0, 0.0, z(6), z(6),
                                                        z(12)]),
    ]

    OPTIONAL = {"linearize": {6, 7}, "closure": {3, 4, 6}, "Kernel": {2, 3},
                "Kernel.evaluate": {0}, "Kernel.implicit": {0}, "bed_load": {4}, "terms": {3}}

    def bad_variants(a):
        n = a.size
        yield "float32", a.astype(np.float32)
        yield "int64", np.zeros(n, dtype=np.int64)
        yield "complex", a.astype(complex)
        yield "object", np.array([object()] * n, dtype=object)
        yield "bytes", bytes(8 * n)
        yield "short", np.zeros(max(n - 1, 0))
        yield "long", np.zeros(n + 1)
        yield "strided", np.zeros(2 * n)[::2]
        yield "string", "x" * (8 * n)

    failures = []

    def expect_raise(label, fn, args):
        print("case", label, flush=True)
        try:
            fn(*args)
        except (TypeError, ValueError, RuntimeError, BufferError):
            return
        failures.append(label)

    for name, fn, args in CALLS:
        fn(*[a.copy() if isinstance(a, np.ndarray) else a for a in args])  # the valid call
        for i, a in enumerate(args):
            if not isinstance(a, np.ndarray):
                continue
            for kind, b in bad_variants(a):
                bad = list(args)
                bad[i] = b
                expect_raise(f"{name} arg {i} {kind}", fn, bad)
            if i not in OPTIONAL.get(name, ()):
                bad = list(args)
                bad[i] = None
                expect_raise(f"{name} arg {i} None", fn, bad)

    # uninitialised, twice initialised, keywords, laws and beds that are not
    blank = C.Kernel.__new__(C.Kernel)
    expect_raise("Kernel.evaluate uninitialised", blank.evaluate,
                 [ref, y, z(6), z(24), z(25), z(6), z(6), z(9)])
    expect_raise("Kernel.implicit uninitialised", blank.implicit,
                 [ref, y, 1e-3, np.eye(6).ravel(), Xd.copy(), z(31), z(6), z(24), z(25), z(6),
                  z(9)])
    expect_raise("Kernel re-init", kernel.__init__, [geom, par, law_r, tr])
    expect_raise("Kernel keyword", lambda: C.Kernel(geom, par, law_r, precession=tr), [])
    for label, law in [("code 0.5", np.r_[0.5, law_r[1:]]), ("eps 0", np.r_[law_r[:4], 0, 0]),
                       ("NaN gain", np.r_[law_r[:2], np.nan, law_r[3:]]),
                       ("negative limit", np.r_[law_c[:-1], -1.0]),
                       ("robust code, CTC length", np.r_[1.0, law_c[1:]])]:
        expect_raise(f"linearize law {label}", C.linearize,
                     [par, law, X, Xd, ref, z(6), None, None])
        expect_raise(f"Kernel law {label}", C.Kernel, [geom, par, law, tr])
    for label, head in [("n huge", 2.0**62), ("n negative", -1.0), ("n NaN", np.nan),
                        ("n fraction", 0.5)]:
        b = bed.copy()
        b[0] = head
        expect_raise(f"bed_load {label}", C.bed_load, [b, X, Xd, z(6), None])
    # a law array changed after the Kernel was built is not read: the Kernel holds a copy
    law = law_r.copy()
    k2 = C.Kernel(geom, par, law, tr)
    law[0] = 0.0
    out = z(6)
    assert k2.evaluate(ref, y, out, z(24), z(25), z(6), z(6), z(9))
    # NaN inputs are not "ok"
    assert not C.linearize(par, law_r, X * np.nan, Xd, ref, z(6), None, None)
    print("FAILURES", failures, flush=True)
    sys.exit(1 if failures else 0)
''')


def test_no_call_with_bad_arguments_crashes_or_passes_silently():
    run = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                         timeout=600)
    lines = run.stdout.strip().splitlines()
    assert run.returncode >= 0, f"killed by signal {-run.returncode} in {lines[-1:]}"
    assert run.returncode == 0, (lines[-1:], run.stderr[-2000:])
    cases = [x for x in lines if x.startswith("case ")]
    assert len(cases) > 300  # every function × argument × variant was tried
