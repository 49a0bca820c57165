/* The Python face of the compiled controller step (crusher_chain.h): chain_new, chain_step,
 * chain_state, chain_free. Every negative status becomes a ValueError naming it. */
#include <Python.h>

#include "buffers.h"
#include "crusher_chain.h"
#include "lagrange.h"
#include "pychain.h"
#include "stage.h"

static int sized(Py_buffer *b, Py_ssize_t n, const char *what) {
    if (b->len != n * (Py_ssize_t)sizeof(double)) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd values, got %zd", what, n,
                     b->len / (Py_ssize_t)sizeof(double));
        return 0;
    }
    return 1;
}

static PyObject *failed(int status) {
    PyErr_Format(PyExc_ValueError, "compiled controller: %s (status %d)",
                 crusher_chain_message(status), status);
    return NULL;
}

/* chain_new(rate, law, law_vector, model, stroke_min, stroke_max, trajectory, offsets,
 *           pose_input, delay, Phi, Gamma, L, fvec, bed or None, bed_ramp, lead, X0, Xd0,
 *           hold[, supervisor[, estimator[, css_loop, chamber[, repetitive]]]]) -> handle;
 *           repetitive: the harmonic compensator's settings; supervisor: its
 *           packed settings (supervise.h), estimator: the bed estimator's (CHAIN_EST_LENGTH),
 *           css_loop and chamber: the CSS loop's and the controller's chamber (css.h); None:
 *           none */
static PyObject *py_chain_new(PyObject *self, PyObject *args) {
    double rate, smin, smax, ramp, lead;
    int law, pose_input, delay, hold;
    Py_buffer lv, model, traj, off, Phi, Gamma, L, fvec, X0, Xd0, bed = {0}, sup = {0},
              est = {0}, cssl = {0}, cham = {0}, repb = {0};
    PyObject *bedo, *supo = Py_None, *esto = Py_None, *csso = Py_None, *chamo = Py_None;
    PyObject *repo = Py_None;
    PyObject *ret = NULL;
    if (!PyArg_ParseTuple(args, "diO&O&ddO&O&iiO&O&O&O&OddO&O&p|OOOOO", &rate, &law, f64_in,
                          &lv, f64_in, &model, &smin, &smax, f64_in, &traj, f64_in, &off,
                          &pose_input, &delay, f64_in, &Phi, f64_in, &Gamma, f64_in, &L,
                          f64_in, &fvec, &bedo, &ramp, &lead, f64_in, &X0, f64_in, &Xd0, &hold,
                          &supo, &esto, &csso, &chamo, &repo))
        return NULL;
    Py_ssize_t n = Gamma.len / (Py_ssize_t)sizeof(double);
    if (bedo != Py_None && !get_f64(bedo, &bed, 0, "bed")) goto done;
    if (supo != Py_None && !get_f64(supo, &sup, 0, "supervisor")) goto done;
    if (esto != Py_None && (!get_f64(esto, &est, 0, "estimator")
                            || !sized(&est, CHAIN_EST_LENGTH, "estimator"))) goto done;
    if (csso != Py_None && (!get_f64(csso, &cssl, 0, "css_loop")
                            || !get_f64(chamo, &cham, 0, "chamber"))) goto done;
    if (repo != Py_None && !get_f64(repo, &repb, 0, "repetitive")) goto done;
    if (sized(&model, LAGRANGE_NPARAM, "model") && sized(&traj, STAGE_NTRAJ, "trajectory")
        && sized(&off, 6, "offsets") && sized(&Phi, n * n, "Phi") && sized(&L, n, "L")
        && sized(&fvec, n, "fvec") && sized(&X0, 6, "X0") && sized(&Xd0, 6, "Xd0")) {
        crusher_chain_config cfg = {
            .rate = rate, .law = law, .law_vector = lv.buf,
            .law_length = (int)(lv.len / (Py_ssize_t)sizeof(double)), .model = model.buf,
            .stroke_min = smin, .stroke_max = smax, .trajectory = traj.buf, .offsets = off.buf,
            .pose_input = pose_input, .delay = delay, .states = (int)n, .Phi = Phi.buf,
            .Gamma = Gamma.buf, .L = L.buf, .fvec = fvec.buf,
            .bed = bedo == Py_None ? NULL : bed.buf,
            .bed_length = bedo == Py_None ? 0 : (long)(bed.len / (Py_ssize_t)sizeof(double)),
            .bed_ramp = ramp, .lead = lead, .X0 = X0.buf, .Xd0 = Xd0.buf, .hold = hold,
            .supervisor = supo == Py_None ? NULL : sup.buf,
            .supervisor_length = supo == Py_None ? 0
                                 : (long)(sup.len / (Py_ssize_t)sizeof(double)),
            .estimator = esto == Py_None ? NULL : est.buf,
            .css_loop = csso == Py_None ? NULL : cssl.buf,
            .css_loop_length = csso == Py_None ? 0 : (long)(cssl.len / (Py_ssize_t)sizeof(double)),
            .chamber = csso == Py_None ? NULL : cham.buf,
            .chamber_length = csso == Py_None ? 0 : (long)(cham.len / (Py_ssize_t)sizeof(double)),
            .repetitive = repo == Py_None ? NULL : repb.buf,
            .repetitive_length = repo == Py_None ? 0
                                 : (long)(repb.len / (Py_ssize_t)sizeof(double))};
        int h = crusher_chain_new(&cfg);
        ret = h > 0 ? PyLong_FromLong(h) : failed(h);
    }
done:
    if (bed.obj) PyBuffer_Release(&bed);
    if (sup.obj) PyBuffer_Release(&sup);
    if (est.obj) PyBuffer_Release(&est);
    if (cssl.obj) PyBuffer_Release(&cssl);
    if (cham.obj) PyBuffer_Release(&cham);
    if (repb.obj) PyBuffer_Release(&repb);
    PyBuffer_Release(&lv); PyBuffer_Release(&model); PyBuffer_Release(&traj);
    PyBuffer_Release(&off); PyBuffer_Release(&Phi); PyBuffer_Release(&Gamma);
    PyBuffer_Release(&L); PyBuffer_Release(&fvec); PyBuffer_Release(&X0);
    PyBuffer_Release(&Xd0);
    return ret;
}

/* chain_step(handle, t, readings, command[, X, Xd, f, applied]) -> Newton iterations; the
 * optional outputs receive the state after the step (crusher_chain_state), in the same call */
static PyObject *py_chain_step(PyObject *self, PyObject *args) {
    int h;
    double t;
    Py_buffer r, out, st[4] = {{0}};
    PyObject *so[4] = {NULL, NULL, NULL, NULL}, *ret = NULL;
    if (!PyArg_ParseTuple(args, "idO&O&|OOOO", &h, &t, f64_in, &r, f64_out, &out, &so[0],
                          &so[1], &so[2], &so[3])) return NULL;
    int n = 0, ok = sized(&r, 6, "readings") && sized(&out, 6, "command");
    static const char *names[4] = {"X", "Xd", "f", "applied"};
    for (; ok && n < 4 && so[n] != NULL; n++)
        ok = get_f64(so[n], &st[n], 1, names[n]) && sized(&st[n], 6, names[n]);
    if (ok && n != 0 && n != 4) {
        PyErr_SetString(PyExc_TypeError, "chain_step: give all four state outputs or none");
        ok = 0;
    }
    if (ok) {
        int s = crusher_chain_step(h, t, r.buf, out.buf);
        if (s >= 0 && n == 4)
            crusher_chain_state(h, st[0].buf, st[1].buf, st[2].buf, st[3].buf);
        ret = s >= 0 ? PyLong_FromLong(s) : failed(s);
    }
    for (int k = 0; k < 4; k++)
        if (st[k].obj) PyBuffer_Release(&st[k]);
    PyBuffer_Release(&r); PyBuffer_Release(&out);
    return ret;
}

/* chain_state(handle, X, Xd, f, applied) */
static PyObject *py_chain_state(PyObject *self, PyObject *args) {
    int h;
    Py_buffer X, Xd, f, a;
    PyObject *ret = NULL;
    if (!PyArg_ParseTuple(args, "iO&O&O&O&", &h, f64_out, &X, f64_out, &Xd, f64_out, &f,
                          f64_out, &a)) return NULL;
    if (sized(&X, 6, "X") && sized(&Xd, 6, "Xd") && sized(&f, 6, "f") && sized(&a, 6, "applied")) {
        int s = crusher_chain_state(h, X.buf, Xd.buf, f.buf, a.buf);
        if (s == 0) {
            ret = Py_None;
            Py_INCREF(ret);
        } else {
            ret = failed(s);
        }
    }
    PyBuffer_Release(&X); PyBuffer_Release(&Xd); PyBuffer_Release(&f); PyBuffer_Release(&a);
    return ret;
}

/* chain_free(handle) */
static PyObject *py_chain_free(PyObject *self, PyObject *args) {
    int h;
    if (!PyArg_ParseTuple(args, "i", &h)) return NULL;
    int s = crusher_chain_free(h);
    if (s < 0) return failed(s);
    Py_RETURN_NONE;
}

/* chain_readings(handle, out): the readings the last step's estimator used */
static PyObject *py_chain_readings(PyObject *self, PyObject *args) {
    int h;
    Py_buffer out;
    PyObject *ret = NULL;
    if (!PyArg_ParseTuple(args, "iO&", &h, f64_out, &out)) return NULL;
    if (sized(&out, 6, "readings")) {
        int s = crusher_chain_readings(h, out.buf);
        if (s == 0) {
            ret = Py_None;
            Py_INCREF(ret);
        } else {
            ret = failed(s);
        }
    }
    PyBuffer_Release(&out);
    return ret;
}

/* chain_css(handle) -> (the CSS loop's height offset [m], the CSS it measured [m]) */
static PyObject *py_chain_css(PyObject *self, PyObject *args) {
    int h;
    double off, meas;
    if (!PyArg_ParseTuple(args, "i", &h)) return NULL;
    int s = crusher_chain_css(h, &off, &meas);
    if (s < 0) return failed(s);
    return Py_BuildValue("(dd)", off, meas);
}

/* chain_bed_factor(handle) -> the bed estimator's factor */
static PyObject *py_chain_bed_factor(PyObject *self, PyObject *args) {
    int h;
    double theta;
    if (!PyArg_ParseTuple(args, "i", &h)) return NULL;
    int s = crusher_chain_bed_factor(h, &theta);
    if (s < 0) return failed(s);
    return PyFloat_FromDouble(theta);
}

/* chain_version(handle) -> the supervisor's record version (crusher_chain_events) */
static PyObject *py_chain_version(PyObject *self, PyObject *args) {
    int h, version;
    if (!PyArg_ParseTuple(args, "i", &h)) return NULL;
    int s = crusher_chain_events(h, NULL, 0, &version, NULL);
    if (s < 0) return failed(s);
    return PyLong_FromLong(version);
}

/* chain_events(handle) -> (detected, [(kind, leg, action, detected_at, cleared_at, value)],
 * (residual_max, innovation_max)) */
static PyObject *py_chain_events(PyObject *self, PyObject *args) {
    int h, version;
    double envelope[2];
    static crusher_chain_event ev[CHAIN_SUP_EVENTS];
    if (!PyArg_ParseTuple(args, "i", &h)) return NULL;
    int s = crusher_chain_events(h, ev, CHAIN_SUP_EVENTS, &version, envelope);
    if (s < 0) return failed(s);
    int kept = s < CHAIN_SUP_EVENTS ? s : CHAIN_SUP_EVENTS;
    PyObject *list = PyList_New(kept);
    if (list == NULL) return NULL;
    for (int k = 0; k < kept; k++) {
        PyObject *e = Py_BuildValue("(iiiddd)", ev[k].kind, ev[k].leg, ev[k].action,
                                    ev[k].detected_at, ev[k].cleared_at, ev[k].value);
        if (e == NULL) {
            Py_DECREF(list);
            return NULL;
        }
        PyList_SET_ITEM(list, k, e);
    }
    return Py_BuildValue("(iN(dd))", s, list, envelope[0], envelope[1]);
}

/* chain_message(status) -> the status in words */
static PyObject *py_chain_message(PyObject *self, PyObject *args) {
    int s;
    if (!PyArg_ParseTuple(args, "i", &s)) return NULL;
    return PyUnicode_FromString(crusher_chain_message(s));
}

static PyMethodDef chain_methods[] = {
    {"chain_new", py_chain_new, METH_VARARGS,
     "chain_new(rate, law, law_vector, model, stroke_min, stroke_max, trajectory, offsets, "
     "pose_input, delay, Phi, Gamma, L, fvec, bed, bed_ramp, lead, X0, Xd0, hold"
     "[, supervisor[, estimator[, css_loop, chamber[, repetitive]]]]) -> handle"},
    {"chain_step", py_chain_step, METH_VARARGS,
     "chain_step(handle, t, readings, command[, X, Xd, f, applied]) -> forward-kinematics "
     "iterations (the state outputs filled in the same call)"},
    {"chain_state", py_chain_state, METH_VARARGS, "chain_state(handle, X, Xd, f, applied)"},
    {"chain_free", py_chain_free, METH_VARARGS, "chain_free(handle)"},
    {"chain_readings", py_chain_readings, METH_VARARGS,
     "chain_readings(handle, out): the readings [m] the last step's estimator used"},
    {"chain_css", py_chain_css, METH_VARARGS,
     "chain_css(handle) -> (the CSS loop's height offset [m], the CSS measured [m])"},
    {"chain_bed_factor", py_chain_bed_factor, METH_VARARGS,
     "chain_bed_factor(handle) -> the bed estimator's factor (1 without one)"},
    {"chain_version", py_chain_version, METH_VARARGS,
     "chain_version(handle) -> the supervisor's record version (changes with each detection)"},
    {"chain_events", py_chain_events, METH_VARARGS,
     "chain_events(handle) -> (detections, [(kind, leg, action, detected_at, cleared_at, "
     "value)], (residual_max [N], innovation_max [m]))"},
    {"chain_message", py_chain_message, METH_VARARGS, "chain_message(status) -> str"},
    {NULL, NULL, 0, NULL}};

int chain_register(PyObject *m) { return PyModule_AddFunctions(m, chain_methods); }
