/* crusher_pin._compiled: Python bindings of the compiled twins (closure.c, lagrange.c, laws.c,
 * stage.c, bed.c; engine.c adds its own type).
 *
 * Every function takes float64 buffers (NumPy arrays) and fills the output buffers it is
 * given; shapes are checked by size. The Python code in crusher_pin.machine.model (closure),
 * crusher_pin.machine.lagrange, crusher_pin.control.laws, crusher_pin.sim.plant and crusher_pin.sim.closed_loop
 * is the reference implementation.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#include "bed.h"
#include "buffers.h"
#include "checks.h"
#include "closure.h"
#include "css.h"
#include "engine.h"
#include "lagrange.h"
#include "laws.h"
#include "pychain.h"
#include "stage.h"

static int need(Py_buffer *b, Py_ssize_t n, const char *what) {
    if (b->len != n * (Py_ssize_t)sizeof(double)) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd float64 values, got %zd bytes", what,
                     n, b->len);
        return 0;
    }
    return 1;
}

/* 1 when law (n doubles) is a computed-torque or robust law vector (laws.h): the code exactly
 * 0 or 1 with its length, every value finite, the force limit >= 0 and the robust boundary
 * layer eps > 0; else 0 with a ValueError */
int law_ok(const double *l, Py_ssize_t n) {
    const char *why = NULL;
    if (n < 1 || !((l[0] == LAW_CTC && n == LAW_NPARAM_CTC)
                   || (l[0] == LAW_ROBUST && n == LAW_NPARAM_ROBUST)))
        why = "not a computed-torque (code 0, 14 values) or robust (code 1, 6 values) law vector";
    for (Py_ssize_t i = 0; !why && i < n; i++)
        if (!isfinite(l[i])) why = "a value is not finite";
    if (!why && l[n - 1] < 0) why = "the force limit must be >= 0 (0: none)";
    if (!why && l[0] == LAW_ROBUST && !(l[4] > 0)) why = "the boundary layer eps must be > 0";
    if (why) PyErr_Format(PyExc_ValueError, "law: %s", why);
    return why == NULL;
}

static int law_size_ok(Py_buffer *law) {
    return law_ok(law->buf, law->len / (Py_ssize_t)sizeof(double));
}

/* 1 when every value of b is finite */
static int all_finite(const Py_buffer *b) {
    const double *v = b->buf;
    for (Py_ssize_t i = 0; i < b->len / (Py_ssize_t)sizeof(double); i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* 1 when bed (len doubles) is a packed bed (bed.h) of a sane size; else 0 with a ValueError */
int bed_ok(const double *b, Py_ssize_t len) {
    if (bed_check(b, (long)len)) return 1;
    PyErr_SetString(PyExc_ValueError, "bed: not a packed bed vector (see bed.h): 1 <= n <= 1e7 "
                                      "elements, 1 <= nseg <= 1e4 pieces, refill 0 or 1, "
                                      "1 <= sectors <= 512 dividing n, 11 + 6 n / sectors + 4 "
                                      "sectors + 4 nseg values");
    return 0;
}

/* terms(params, X, Xd, w or None, M, cw, G, J): X etc. hold n states back to back */
static PyObject *py_terms(PyObject *self, PyObject *args) {
    Py_buffer q, X, Xd, M, cw, G, J, w = {0};
    PyObject *wobj;
    if (!PyArg_ParseTuple(args, "O&O&O&OO&O&O&O&", f64_in, &q, f64_in, &X, f64_in, &Xd, &wobj, f64_out, &M, f64_out, &cw, f64_out, &G, f64_out, &J))
        return NULL;
    PyObject *ret = NULL;
    int has_w = wobj != Py_None;
    if (has_w && !get_f64(wobj, &w, 0, "w")) goto done;
    Py_ssize_t n = X.len / (6 * (Py_ssize_t)sizeof(double));
    if (!need(&q, LAGRANGE_NPARAM, "params") || !need(&X, 6 * n, "X") || !need(&Xd, 6 * n, "Xd")
        || (has_w && !need(&w, 6 * n, "w")) || !need(&M, 36 * n, "M")
        || !need(&cw, 6 * n, "cw") || !need(&G, 6 * n, "G") || !need(&J, 36 * n, "J"))
        goto done;
    Params p;
    lagrange_unpack((const double *)q.buf, &p);
    const double *x = X.buf, *xd = Xd.buf, *ww = has_w ? w.buf : NULL;
    double *m = M.buf, *c = cw.buf, *g = G.buf, *j = J.buf;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t s = 0; s < n; s++)
        lagrange_terms(&p, x + 6 * s, xd + 6 * s, ww ? ww + 6 * s : NULL, m + 36 * s, c + 6 * s,
                       g + 6 * s, j + 36 * s);
    Py_END_ALLOW_THREADS
    ret = Py_None;
    Py_INCREF(ret);
done:
    if (has_w && w.obj) PyBuffer_Release(&w);
    PyBuffer_Release(&q); PyBuffer_Release(&X); PyBuffer_Release(&Xd);
    PyBuffer_Release(&M); PyBuffer_Release(&cw); PyBuffer_Release(&G); PyBuffer_Release(&J);
    return ret;
}

/* linearize(params, law, X, Xd, ref, tau, dtau_dX or None, dtau_dXd or None) -> bool */
static PyObject *py_linearize(PyObject *self, PyObject *args) {
    Py_buffer q, law, X, Xd, ref, tau, dX = {0}, dXd = {0};
    PyObject *dXo, *dXdo, *ret = NULL;
    if (!PyArg_ParseTuple(args, "O&O&O&O&O&O&OO", f64_in, &q, f64_in, &law, f64_in, &X, f64_in, &Xd, f64_in, &ref, f64_out, &tau, &dXo, &dXdo))
        return NULL;
    if (dXo != Py_None && !get_f64(dXo, &dX, 1, "dtau_dX")) goto done;
    if (dXdo != Py_None && !get_f64(dXdo, &dXd, 1, "dtau_dXd")) goto done;
    if (!need(&q, LAGRANGE_NPARAM, "params") || !law_size_ok(&law) || !need(&X, 6, "X")
        || !need(&Xd, 6, "Xd") || !need(&ref, 18, "ref") || !need(&tau, 6, "tau")
        || (dX.obj && !need(&dX, 36, "dtau_dX")) || (dXd.obj && !need(&dXd, 36, "dtau_dXd")))
        goto done;
    Params p;
    lagrange_unpack((const double *)q.buf, &p);
    int rc = law_linearize(&p, law.buf, X.buf, Xd.buf, ref.buf, tau.buf,
                           dX.obj ? dX.buf : NULL, dXd.obj ? dXd.buf : NULL);
    /* a singular Jacobian, or inputs that were not finite: not ok */
    ret = PyBool_FromLong(rc == 0 && all_finite(&tau) && (!dX.obj || all_finite(&dX))
                          && (!dXd.obj || all_finite(&dXd)));
done:
    if (dX.obj) PyBuffer_Release(&dX);
    if (dXd.obj) PyBuffer_Release(&dXd);
    PyBuffer_Release(&q); PyBuffer_Release(&law); PyBuffer_Release(&X); PyBuffer_Release(&Xd);
    PyBuffer_Release(&ref); PyBuffer_Release(&tau);
    return ret;
}

/* solve_feedback(params, law, X, ref, B, c, b, Xd (in/out), tau) -> iterations or -1 */
static PyObject *py_solve_feedback(PyObject *self, PyObject *args) {
    Py_buffer q, law, X, ref, B, b, Xd, tau;
    double c;
    PyObject *ret = NULL;
    if (!PyArg_ParseTuple(args, "O&O&O&O&O&dO&O&O&", f64_in, &q, f64_in, &law, f64_in, &X, f64_in, &ref, f64_in, &B, &c, f64_in, &b, f64_out, &Xd, f64_out, &tau))
        return NULL;
    if (!need(&q, LAGRANGE_NPARAM, "params") || !law_size_ok(&law) || !need(&X, 6, "X")
        || !need(&ref, 18, "ref") || !need(&B, 36, "B") || !need(&b, 6, "b")
        || !need(&Xd, 6, "Xd") || !need(&tau, 6, "tau"))
        goto done;
    Params p;
    lagrange_unpack((const double *)q.buf, &p);
    int it = feedback_solve(&p, law.buf, X.buf, ref.buf, B.buf, c, b.buf, Xd.buf, tau.buf);
    ret = PyLong_FromLong(it >= 0 && isfinite(c) && all_finite(&Xd) && all_finite(&tau) ? it : -1);
done:
    PyBuffer_Release(&q); PyBuffer_Release(&law); PyBuffer_Release(&X); PyBuffer_Release(&ref);
    PyBuffer_Release(&B); PyBuffer_Release(&b); PyBuffer_Release(&Xd); PyBuffer_Release(&tau);
    return ret;
}

/* closure(geom, p, R, pd or None, om or None, legs, rates or None) */
static PyObject *py_closure(PyObject *self, PyObject *args) {
    Py_buffer g, p, R, legs, pd = {0}, om = {0}, rates = {0};
    PyObject *pdo, *omo, *rateso, *ret = NULL;
    if (!PyArg_ParseTuple(args, "O&O&O&OOO&O", f64_in, &g, f64_in, &p, f64_in, &R, &pdo, &omo, f64_out, &legs, &rateso))
        return NULL;
    int with_rates = rateso != Py_None;
    if (with_rates && (!get_f64(pdo, &pd, 0, "pd") || !get_f64(omo, &om, 0, "omega")
                       || !get_f64(rateso, &rates, 1, "rates")))
        goto done;
    if (!need(&g, CLOSURE_NGEOM, "geometry") || !need(&p, 3, "p") || !need(&R, 9, "R")
        || !need(&legs, 18, "legs")
        || (with_rates && (!need(&pd, 3, "pd") || !need(&om, 3, "omega") || !need(&rates, 18, "rates"))))
        goto done;
    closure_legs(g.buf, p.buf, R.buf, with_rates ? pd.buf : NULL, with_rates ? om.buf : NULL,
                 legs.buf, with_rates ? rates.buf : NULL);
    ret = Py_None;
    Py_INCREF(ret);
done:
    if (pd.obj) PyBuffer_Release(&pd);
    if (om.obj) PyBuffer_Release(&om);
    if (rates.obj) PyBuffer_Release(&rates);
    PyBuffer_Release(&g); PyBuffer_Release(&p); PyBuffer_Release(&R); PyBuffer_Release(&legs);
    return ret;
}

/* loop_drift(geom, legs, p, R) -> float */
static PyObject *py_loop_drift(PyObject *self, PyObject *args) {
    Py_buffer g, legs, p, R;
    PyObject *ret = NULL;
    if (!PyArg_ParseTuple(args, "O&O&O&O&", f64_in, &g, f64_in, &legs, f64_in, &p, f64_in, &R)) return NULL;
    if (need(&g, CLOSURE_NGEOM, "geometry") && need(&legs, 18, "legs") && need(&p, 3, "p")
        && need(&R, 9, "R"))
        ret = PyFloat_FromDouble(closure_drift(g.buf, legs.buf, p.buf, R.buf));
    PyBuffer_Release(&g); PyBuffer_Release(&legs); PyBuffer_Release(&p); PyBuffer_Release(&R);
    return ret;
}

/* -- the closed-loop stage kernel --------------------------------------------------------- */
typedef struct {
    PyObject_HEAD
    double geometry[CLOSURE_NGEOM], law[LAW_NPARAM_CTC], traj[STAGE_NTRAJ]; /* copies: nothing the
                                                                     caller can change later */
    int has_law, has_traj, ready;
    Stage stage;
} KernelObject;

static int kernel_ready(KernelObject *self) {
    if (!self->ready) PyErr_SetString(PyExc_RuntimeError, "Kernel: not initialised");
    return self->ready;
}

/* the reference argument of the kernel's methods: a time t [s] (the compiled precession),
 * an (18,) buffer, or None (held forces: no law). Returns 1 with ref set, 0 for None, -1 on
 * error. */
static int get_reference(KernelObject *self, PyObject *o, double *out, Py_buffer *view) {
    if (o == Py_None) return 0;
    if (PyFloat_Check(o)) {
        if (!self->has_traj) {
            PyErr_SetString(PyExc_ValueError, "reference: a time needs the kernel's trajectory");
            return -1;
        }
        stage_precession(self->traj, PyFloat_AS_DOUBLE(o), out);
        return 1;
    }
    if (!get_f64(o, view, 0, "ref")) return -1;
    if (!need(view, 18, "ref")) return -1;
    memcpy(out, view->buf, 18 * sizeof(double));
    return 1;
}

static void Kernel_dealloc(KernelObject *self) { Py_TYPE(self)->tp_free((PyObject *)self); }

/* Kernel(geometry, lagrange_params, law or None, precession or None): copies all four */
static int Kernel_init(KernelObject *self, PyObject *args, PyObject *kwds) {
    PyObject *lawo, *trajo = Py_None;
    Py_buffer g = {0}, m = {0}, l = {0}, t = {0};
    int rc = -1;
    if (self->ready) {
        PyErr_SetString(PyExc_RuntimeError, "Kernel: already initialised");
        return -1;
    }
    if (kwds != NULL && PyDict_Size(kwds) > 0) {
        PyErr_SetString(PyExc_TypeError, "Kernel() takes positional arguments only");
        return -1;
    }
    if (!PyArg_ParseTuple(args, "O&O&O|O", f64_in, &g, f64_in, &m, &lawo, &trajo)) return -1;
    if (!need(&g, CLOSURE_NGEOM, "geometry") || !need(&m, LAGRANGE_NPARAM, "params")
        || !all_finite(&g) || !all_finite(&m)) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "Kernel: geometry and params "
                                                                 "must be finite");
        goto done;
    }
    self->has_traj = trajo != Py_None;
    if (self->has_traj && (!get_f64(trajo, &t, 0, "precession") || !need(&t, STAGE_NTRAJ, "precession")))
        goto done;
    self->has_law = lawo != Py_None;
    if (self->has_law && (!get_f64(lawo, &l, 0, "law") || !law_size_ok(&l))) goto done;
    memcpy(self->geometry, g.buf, sizeof self->geometry);
    if (self->has_law) memcpy(self->law, l.buf, l.len);
    if (self->has_traj) memcpy(self->traj, t.buf, sizeof self->traj);
    self->stage.geometry = self->geometry;
    lagrange_unpack(m.buf, &self->stage.model);
    self->stage.law = self->has_law ? self->law : NULL;
    self->ready = 1;
    rc = 0;
done:
    if (g.obj) PyBuffer_Release(&g);
    if (m.obj) PyBuffer_Release(&m);
    if (l.obj) PyBuffer_Release(&l);
    if (t.obj) PyBuffer_Release(&t);
    return rc;
}

/* evaluate(ref, y, tau, v, qdot, X, Xd, R) -> ok: forces (the law's at ref — a time or an (18,)
 * reference — or tau as given with ref None), tree velocity and dq/dt at state y */
static PyObject *Kernel_evaluate(KernelObject *self, PyObject *args) {
    PyObject *refo, *ret = NULL;
    Py_buffer ref = {0}, y, tau, v, qd, X, Xd, R;
    double refv[18];
    if (!kernel_ready(self)) return NULL;
    if (!PyArg_ParseTuple(args, "OO&O&O&O&O&O&O&", &refo, f64_in, &y, f64_out, &tau, f64_out, &v, f64_out, &qd, f64_out, &X, f64_out, &Xd, f64_out, &R))
        return NULL;
    int got = self->has_law ? get_reference(self, refo, refv, &ref) : 0;
    if (got < 0) goto done;
    int with_law = got == 1;
    if (!need(&y, STAGE_NY, "y") || !need(&tau, 6, "tau")
        || !need(&v, STAGE_NV, "v") || !need(&qd, STAGE_NQ, "qdot") || !need(&X, 6, "X")
        || !need(&Xd, 6, "Xd") || !need(&R, 9, "R"))
        goto done;
    Stage st = self->stage;
    if (!with_law) st.law = NULL;
    int rc = stage_evaluate(&st, with_law ? refv : NULL, y.buf, tau.buf, v.buf, qd.buf, X.buf,
                            Xd.buf, R.buf);
    ret = PyBool_FromLong(rc == 0 && all_finite(&tau) && all_finite(&v));
done:
    if (ref.obj) PyBuffer_Release(&ref);
    PyBuffer_Release(&y); PyBuffer_Release(&tau); PyBuffer_Release(&v); PyBuffer_Release(&qd);
    PyBuffer_Release(&X); PyBuffer_Release(&Xd); PyBuffer_Release(&R);
    return ret;
}

/* implicit(ref or None, r, c, A, Xd, y, tau, v, qdot, X, R) -> Newton iterations (-1: failed) */
static PyObject *Kernel_implicit(KernelObject *self, PyObject *args) {
    PyObject *refo, *ret = NULL;
    Py_buffer ref = {0}, r, A, Xd, y, tau, v, qd, X, R;
    double c, refv[18];
    if (!kernel_ready(self)) return NULL;
    if (!PyArg_ParseTuple(args, "OO&dO&O&O&O&O&O&O&O&", &refo, f64_in, &r, &c, f64_in, &A, f64_out, &Xd, f64_out, &y, f64_out, &tau, f64_out, &v, f64_out, &qd, f64_out, &X, f64_out, &R))
        return NULL;
    int got = self->has_law ? get_reference(self, refo, refv, &ref) : 0;
    if (got < 0) goto done;
    int with_law = got == 1;
    if (!need(&r, STAGE_NY, "r") || !need(&A, 36, "A")
        || !need(&Xd, 6, "Xd") || !need(&y, STAGE_NY, "y") || !need(&tau, 6, "tau")
        || !need(&v, STAGE_NV, "v") || !need(&qd, STAGE_NQ, "qdot") || !need(&X, 6, "X")
        || !need(&R, 9, "R"))
        goto done;
    Stage st = self->stage;
    if (!with_law) st.law = NULL;
    int it = stage_implicit(&st, with_law ? refv : NULL, r.buf, c, A.buf, Xd.buf, y.buf,
                            tau.buf, v.buf, qd.buf, X.buf, R.buf);
    ret = PyLong_FromLong(it >= 0 && isfinite(c) && all_finite(&y) && all_finite(&tau) ? it : -1);
done:
    if (ref.obj) PyBuffer_Release(&ref);
    PyBuffer_Release(&r); PyBuffer_Release(&A); PyBuffer_Release(&Xd); PyBuffer_Release(&y);
    PyBuffer_Release(&tau); PyBuffer_Release(&v); PyBuffer_Release(&qd); PyBuffer_Release(&X);
    PyBuffer_Release(&R);
    return ret;
}

static PyMethodDef Kernel_methods[] = {
    {"evaluate", (PyCFunction)Kernel_evaluate, METH_VARARGS,
     "evaluate(ref, y, tau, v, qdot, X, Xd, R) -> ok"},
    {"implicit", (PyCFunction)Kernel_implicit, METH_VARARGS,
     "implicit(ref, r, c, A, Xd, y, tau, v, qdot, X, R) -> Newton iterations, -1 on failure"},
    {NULL, NULL, 0, NULL}};

static PyTypeObject KernelType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "crusher_pin._compiled.Kernel",
    .tp_doc = "Kernel(geometry, lagrange_params, law, precession=None): one closed-loop stage, compiled.",
    .tp_basicsize = sizeof(KernelObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Kernel_init,
    .tp_dealloc = (destructor)Kernel_dealloc,
    .tp_methods = Kernel_methods,
};

/* wrench(R, theta, d, out): the LOCAL wrench of a generalized force d on X */
static PyObject *py_wrench(PyObject *self, PyObject *args) {
    Py_buffer R, th, d, w;
    PyObject *ret = NULL;
    if (!PyArg_ParseTuple(args, "O&O&O&O&", f64_in, &R, f64_in, &th, f64_in, &d, f64_out, &w)) return NULL;
    if (need(&R, 9, "R") && need(&th, 3, "theta") && need(&d, 6, "d") && need(&w, 6, "out")) {
        stage_wrench(R.buf, th.buf, d.buf, w.buf);
        ret = Py_None;
        Py_INCREF(ret);
    }
    PyBuffer_Release(&R); PyBuffer_Release(&th); PyBuffer_Release(&d); PyBuffer_Release(&w);
    return ret;
}

/* precession(traj, t, ref) */
static PyObject *py_precession(PyObject *self, PyObject *args) {
    Py_buffer tr, ref;
    double t;
    PyObject *ret = NULL;
    if (!PyArg_ParseTuple(args, "O&dO&", f64_in, &tr, &t, f64_out, &ref)) return NULL;
    if (need(&tr, STAGE_NTRAJ, "precession") && need(&ref, 18, "ref")) {
        stage_precession(tr.buf, t, ref.buf);
        ret = Py_None;
        Py_INCREF(ret);
    }
    PyBuffer_Release(&tr); PyBuffer_Release(&ref);
    return ret;
}

/* readout(y, X, R, Xd) */
static PyObject *py_readout(PyObject *self, PyObject *args) {
    Py_buffer y, X, R, Xd;
    PyObject *ret = NULL;
    if (!PyArg_ParseTuple(args, "O&O&O&O&", f64_in, &y, f64_out, &X, f64_out, &R, f64_out, &Xd)) return NULL;
    if (need(&y, STAGE_NY, "y") && need(&X, 6, "X") && need(&R, 9, "R") && need(&Xd, 6, "Xd")) {
        stage_readout(y.buf, X.buf, R.buf, Xd.buf);
        ret = Py_None;
        Py_INCREF(ret);
    }
    PyBuffer_Release(&y); PyBuffer_Release(&X); PyBuffer_Release(&R); PyBuffer_Release(&Xd);
    return ret;
}

/* close_loops(geom, q, out) -> drift */
static PyObject *py_close_loops(PyObject *self, PyObject *args) {
    Py_buffer g, q, out;
    PyObject *ret = NULL;
    if (!PyArg_ParseTuple(args, "O&O&O&", f64_in, &g, f64_in, &q, f64_out, &out)) return NULL;
    if (need(&g, CLOSURE_NGEOM, "geometry") && need(&q, 25, "q") && need(&out, 25, "out"))
        ret = PyFloat_FromDouble(closure_close(g.buf, q.buf, out.buf));
    PyBuffer_Release(&g); PyBuffer_Release(&q); PyBuffer_Release(&out);
    return ret;
}

/* bed_load(bed, X, Xd, Q, pressure or None): the material bed's generalized force on X */
static PyObject *py_bed_load(PyObject *self, PyObject *args) {
    Py_buffer bed, X, Xd, Q, pr = {0};
    PyObject *pro, *ret = NULL;
    if (!PyArg_ParseTuple(args, "O&O&O&O&O", f64_in, &bed, f64_in, &X, f64_in, &Xd, f64_out, &Q, &pro)) return NULL;
    const double *b = bed.buf;
    if (!bed_ok(b, bed.len / (Py_ssize_t)sizeof(double))) goto done;
    if (pro != Py_None && !get_f64(pro, &pr, 1, "pressure")) goto done;
    if (need(&X, 6, "X") && need(&Xd, 6, "Xd") && need(&Q, 6, "Q")
        && (pro == Py_None || need(&pr, (Py_ssize_t)b[0], "pressure"))) {
        bed_load(b, X.buf, Xd.buf, Q.buf, pro == Py_None ? NULL : pr.buf);
        ret = Py_None;
        Py_INCREF(ret);
    }
done:
    if (pr.obj) PyBuffer_Release(&pr);
    PyBuffer_Release(&bed); PyBuffer_Release(&X); PyBuffer_Release(&Xd); PyBuffer_Release(&Q);
    return ret;
}

static PyObject *py_closed_side(PyObject *self, PyObject *args) {
    Py_buffer ch, X, out;
    PyObject *ret = NULL;
    if (!PyArg_ParseTuple(args, "O&O&O&", f64_in, &ch, f64_in, &X, f64_out, &out)) return NULL;
    Py_ssize_t n = X.len / (Py_ssize_t)(6 * sizeof(double));
    if (!css_check(ch.buf, ch.len / (Py_ssize_t)sizeof(double))) {
        PyErr_SetString(PyExc_ValueError, "closed_side: not a chamber vector (css.h)");
    } else if (X.len != n * (Py_ssize_t)(6 * sizeof(double))) {
        PyErr_SetString(PyExc_ValueError, "closed_side: X must hold whole poses of 6 values");
    } else if (need(&out, n, "out")) {
        css_closed_side(ch.buf, (long)n, X.buf, out.buf);
        ret = Py_None;
        Py_INCREF(ret);
    }
    PyBuffer_Release(&ch); PyBuffer_Release(&X); PyBuffer_Release(&out);
    return ret;
}

static PyMethodDef methods[] = {
    {"closed_side", py_closed_side, METH_VARARGS,
     "closed_side(chamber, X, out): the closed-side setting [m] at each pose of X (n x 6)."},
    {"bed_load", py_bed_load, METH_VARARGS,
     "bed_load(bed, X, Xd, Q, pressure or None): the material bed's generalized force on X."},
    {"close_loops", py_close_loops, METH_VARARGS,
     "close_loops(geom, q, out) -> drift: q moved onto the loops, and its drift before [m]."},
    {"wrench", py_wrench, METH_VARARGS, "wrench(R, theta, d, out): LOCAL wrench of d on X."},
    {"readout", py_readout, METH_VARARGS, "readout(y, X, R, Xd): the task state of y."},
    {"precession", py_precession, METH_VARARGS,
     "precession(traj, t, ref): the precession reference {X_d, Xd_d, Xdd_d} at t."},
    {"closure", py_closure, METH_VARARGS,
     "closure(geom, p, R, pd, omega, legs, rates): leg joint values (and rates) closing the loops."},
    {"loop_drift", py_loop_drift, METH_VARARGS,
     "loop_drift(geom, legs, p, R) -> largest loop-closure error [m]."},
    {"terms", py_terms, METH_VARARGS,
     "terms(params, X, Xd, w, M, cw, G, J): fill M, C(X,Xd)w, G, J for n states."},
    {"linearize", py_linearize, METH_VARARGS,
     "linearize(params, law, X, Xd, ref, tau, dtau_dX, dtau_dXd) -> ok: a law's forces and "
     "derivatives."},
    {"solve_feedback", py_solve_feedback, METH_VARARGS,
     "solve_feedback(params, law, X, ref, B, c, b, Xd, tau) -> iterations (-1: failed)."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_compiled",
                                    "Compiled twins of the loop closure, the Lagrange model and the control laws.",
                                    -1, methods};

PyMODINIT_FUNC PyInit__compiled(void) {
    if (PyType_Ready(&KernelType) < 0) return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) return NULL;
    Py_INCREF(&KernelType);
    if (PyModule_AddObject(m, "Kernel", (PyObject *)&KernelType) < 0) {
        Py_DECREF(&KernelType);
        Py_DECREF(m);
        return NULL;
    }
    if (engine_register(m) < 0 || chain_register(m) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
