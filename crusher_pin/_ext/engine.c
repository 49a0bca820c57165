/* crusher_pin._compiled.Engine: whole steps of the closed loop in one call (see engine.h).
 *
 * The same algorithm, stage for stage, as crusher_pin.sim.integrators.DenseOutput driving
 * crusher_pin.sim.closed_loop.ClosedLoop (its compiled-kernel path), which stays the reference:
 * an additive Runge-Kutta step of the tableau given (the explicit first stage from the last
 * step's end, implicit stages by stage_implicit with A frozen over the step), the error
 * estimate of the embedded weights on the positions, the step-size rule, the loop projection
 * and the first stage of the next step. Pinocchio's constrained dynamics is called through
 * its Python binding (pin.constraintDynamics and the factorization's solve), which costs
 * about what the same call costs from C++; nothing else of a step runs in the interpreter.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#include "bed.h"
#include "buffers.h"
#include "checks.h"
#include "closure.h"
#include "crusher_chain.h"
#include "engine.h"
#include "laws.h"
#include "stage.h"

#define NQ STAGE_NQ
#define NV STAGE_NV
#define NY STAGE_NY
#define MAX_STAGES 8

/* The plant under held forces between control samples (crusher_pin.sim.held.HeldForces) */
typedef struct {
    double g, longest, tol, H, t;
    int open, has_last;
    /* the open step */
    double t0, y0[NY], alpha[6], A[36], da[6], dA[36], qd[NQ], kappa[NQ], R[9], s, Hs;
    double V[6], D[6], T[6], W[6];
    /* the last step */
    double H0, a0[6], A0[36], qd0[NQ], vm0[6], da0[6], dA0[36], T0[6], q0[NQ], R0[9], W0[6];
    double kappa0[NQ];
    long steps;
    double h_min, h_max, drift_max;
} Held;

/* A digital controller on the exact state (crusher_pin.control.chain.DigitalController with an ideal
 * sensor and no observer): the law at every sample, a delay line, the actuators' lag and
 * saturation (crusher_pin.control.chain.actuators) */
#define DIGITAL_MAX_DELAY 64
typedef struct {
    int every, pieces, d, head;              /* pieces a sample; pieces since the last */
    double ring[DIGITAL_MAX_DELAY * 6];      /* the delay line's d commands, oldest at head */
    double t0, start[6], applied[6], rate, limit;  /* the actuators */
    double command[6], X[6], Xd[6];          /* the last sample's command and state */
    long samples;
    /* or the compiled chain (crusher_chain.h) samples: its handle (> 0), what it reads (leg
     * encoders of resolution [m] with the machine's zero offsets [m], no noise; or the exact
     * pose), and what the record wants of the last sample */
    int chain, encoders, legq[6], iterations_max;
    double resolution, offsets[6], reading[6], f[6];
} Digital;

#define ENGINE_MAX_PROFILE 4096 /* points of a bed profile */

typedef struct {
    PyObject_HEAD
    Stage stage;
    Py_buffer geometry, model, law, traj, bed;
    double lawc[LAW_NPARAM_CTC];
    int has_bed, has_dist, project;
    double dist[7]; /* amplitudes (6) of the paper's disturbance, its frequency [rad/s] */
    double ramp;    /* [s] the bed's feed ramp */
    int nprofile;   /* points of the bed's factor over time (0: none), then (t, factor) */
    double ptime[ENGINE_MAX_PROFILE], pfactor[ENGINE_MAX_PROFILE];
    /* the plant: pin.constraintDynamics(model, data, q, v, tau, cms, cds, prox) and solve */
    PyObject *cd, *cd_args, *solve, *unit;
    Py_buffer qb, vb, taub;
    Py_ssize_t row0; /* first row of the mantle in solve's answer */
    int act[6];
    /* the scheme */
    int s, order;
    double AE[MAX_STAGES * MAX_STAGES], AI[MAX_STAGES * MAX_STAGES], c[MAX_STAGES];
    double eb[MAX_STAGES];
    /* the state, shared with Python: y, f_E and f_I of the first stage, A, Newton's guess, the
     * forces at y */
    Py_buffer yb, feb, fib, Ab, xdb, tub;
    long evaluations, newton, solves;
    /* dense output: the last step's start (t0, y0, y0', tau0) and the time of the state */
    double t, t0, y0[NY], f0[NY], tau0[6];
    int has_prev;
    double guess_ref[6]; /* the reference's rates at the time of Newton's guess (Xd buffer) */
    double drift_max, h_min, h_max;
    long steps, rejected;
    Held held;
    Digital digital;
    /* a called law (a user's own, in Python): fn(t, derivative) reads X, Xd, ref from the
     * shared buffers and writes tau (and dtau/dXd); explicit: it gives no derivative, so it
     * acts in the explicit part (A held at 0: the scheme's explicit tableau) */
    PyObject *lawfn;
    Py_buffer lX, lXd, lref, ltau, ldtau;
    int explicit_law;
    int ready; /* set by a successful __init__; every method checks it */
} EngineObject;

/* StageLawFn of a called law: the state into the shared buffers, fn(t, derivative), the
 * forces (and their derivative) out; -2 when fn raised */
static int call_law(void *ctx, double t, const double *X, const double *Xd, const double *ref,
                    double *tau, double *dtau) {
    EngineObject *e = ctx;
    memcpy(e->lX.buf, X, 6 * sizeof(double));
    memcpy(e->lXd.buf, Xd, 6 * sizeof(double));
    memcpy(e->lref.buf, ref, 18 * sizeof(double));
    PyObject *r = PyObject_CallFunction(e->lawfn, "dO", t, dtau ? Py_True : Py_False);
    if (r == NULL) return -2;
    Py_DECREF(r);
    memcpy(tau, e->ltau.buf, 6 * sizeof(double));
    if (dtau) memcpy(dtau, e->ldtau.buf, 36 * sizeof(double));
    return 0;
}

/* 1, or 0 with an exception when the engine was never (successfully) initialised */
static int ready(EngineObject *e) {
    if (!e->ready) PyErr_SetString(PyExc_RuntimeError, "Engine: not initialised");
    return e->ready;
}

/* 1 when every value is finite and the positive ones > 0, else 0 with an exception */
static int finite_args(const char *what, int n, const double *v, const int *positive) {
    for (int i = 0; i < n; i++)
        if (!isfinite(v[i]) || (positive[i] && !(v[i] > 0))) {
            char *txt = PyOS_double_to_string(v[i], 'r', 0, 0, NULL);
            PyErr_Format(PyExc_ValueError, "Engine.%s: argument %d is %s, it must be finite%s",
                         what, i + 1, txt ? txt : "?", positive[i] ? " and > 0" : "");
            PyMem_Free(txt);
            return 0;
        }
    return 1;
}

static int need_len(Py_buffer *b, Py_ssize_t n, const char *what) {
    if (b->len != n * (Py_ssize_t)sizeof(double)) {
        PyErr_Format(PyExc_ValueError, "Engine: %s: expected %zd float64 values, got %zd bytes",
                     what, n, b->len);
        return 0;
    }
    return 1;
}

/* read an (n,) or (rows, cols) float64 array answer of Pinocchio with its strides */
static int read_matrix(PyObject *o, Py_ssize_t r0, Py_ssize_t rows, Py_ssize_t cols,
                       double *out) {
    Py_buffer v;
    if (PyObject_GetBuffer(o, &v, PyBUF_STRIDED_RO | PyBUF_FORMAT) < 0) return -1;
    int ok = v.format && strcmp(v.format, "d") == 0 && v.itemsize == 8
             && (v.ndim == 1 ? cols == 1 && v.shape[0] >= r0 + rows
                             : v.ndim == 2 && v.shape[0] >= r0 + rows && v.shape[1] == cols);
    if (!ok) {
        PyBuffer_Release(&v);
        PyErr_SetString(PyExc_ValueError, "Engine: unexpected array from Pinocchio");
        return -1;
    }
    Py_ssize_t s0 = v.strides[0], s1 = v.ndim == 2 ? v.strides[1] : 0;
    for (Py_ssize_t i = 0; i < rows; i++)
        for (Py_ssize_t j = 0; j < cols; j++)
            out[i * cols + j] = *(const double *)((const char *)v.buf + (r0 + i) * s0 + j * s1);
    PyBuffer_Release(&v);
    return 0;
}

/* the bed profile's factor at t: piecewise linear, held outside (numpy.interp's formula) */
static double profile(const EngineObject *e, double t) {
    int n = e->nprofile;
    if (t <= e->ptime[0]) return e->pfactor[0];
    if (t >= e->ptime[n - 1]) return e->pfactor[n - 1];
    int lo = 0, hi = n - 1; /* ptime[lo] <= t < ptime[hi] */
    while (hi - lo > 1) {
        int mid = (lo + hi) / 2;
        if (e->ptime[mid] <= t) lo = mid; else hi = mid;
    }
    double slope = (e->pfactor[hi] - e->pfactor[lo]) / (e->ptime[hi] - e->ptime[lo]);
    return slope * (t - e->ptime[lo]) + e->pfactor[lo];
}

/* the plant's external load d(t, X, Xd) on X; with bed not NULL also the bed's part of it */
static void loads(EngineObject *e, double t, const double *X, const double *Xd, double *d,
                  double *bed) {
    for (int i = 0; i < 6; i++) d[i] = 0.0;
    if (e->has_dist) {
        double sn = sin(e->dist[6] * t), cs = cos(e->dist[6] * t);
        double tr[6] = {sn, cs, sn, cs, sn, sn};
        for (int i = 0; i < 6; i++) d[i] = e->dist[i] * tr[i];
    }
    if (e->has_bed) {
        double Q[6];
        bed_load(e->bed.buf, X, Xd, Q, NULL);
        double f = t >= e->ramp ? 1.0 : 0.5 * (1.0 - cos(M_PI * (t > 0 ? t : 0.0) / e->ramp));
        double k = e->nprofile > 0 ? profile(e, t) : 1.0;
        for (int i = 0; i < 6; i++) {
            Q[i] = f == 1.0 ? Q[i] : f * Q[i];
            Q[i] = e->nprofile > 0 ? k * Q[i] : Q[i];
            d[i] += Q[i];
            if (bed) bed[i] = Q[i];
        }
    } else if (bed) {
        for (int i = 0; i < 6; i++) bed[i] = 0.0;
    }
}


/* the mantle's acceleration (6) at (q, v) under tau and the load at (t, X, Xd); with A not
 * NULL also its response to the forces, A = da/dtau (6x6). 0, or -1 with an exception. */
static int plant(EngineObject *e, double t, const double *q, const double *v, const double *tau,
                 const double *X, const double *Xd, const double *R, double *a, double *A) {
    double *qq = e->qb.buf, *vv = e->vb.buf, *tt = e->taub.buf;
    memcpy(qq, q, NQ * sizeof(double));
    memcpy(vv, v, NV * sizeof(double));
    memset(tt, 0, NV * sizeof(double));
    for (int i = 0; i < 6; i++) tt[e->act[i]] = tau[i];
    if (e->has_dist || e->has_bed) {
        double d[6];
        loads(e, t, X, Xd, d, NULL);
        stage_wrench(R, X + 3, d, tt + 18);
    }
    e->evaluations++;
    PyObject *res = PyObject_Call(e->cd, e->cd_args, NULL);
    if (res == NULL) return -1;
    int rc = read_matrix(res, 18, 6, 1, a);
    Py_DECREF(res);
    if (rc < 0 || A == NULL) return rc;
    res = PyObject_CallOneArg(e->solve, e->unit);
    if (res == NULL) return -1;
    rc = read_matrix(res, e->row0, 6, 6, A);
    Py_DECREF(res);
    return rc;
}

/* f_E = (qdot, a - A tau), f_I = (0, A tau) */
static void split(const double *A, const double *tau, const double *qd, const double *a,
                  double *fE, double *fI) {
    memcpy(fE, qd, NQ * sizeof(double));
    memset(fI, 0, NQ * sizeof(double));
    for (int i = 0; i < 6; i++) {
        double at = 0.0;
        for (int j = 0; j < 6; j++) at += A[6 * i + j] * tau[j];
        fI[NQ + i] = at;
        fE[NQ + i] = a[i] - at;
    }
}

/* the first stage at (t, y) from what the last stage left (tau, v, qd, X, Xd, R) */
static int first_stage(EngineObject *e, double t, const double *tau, const double *v,
                       const double *qd, const double *X, const double *Xd, const double *R) {
    double a[6], *A = e->Ab.buf;
    if (plant(e, t, e->yb.buf, v, tau, X, Xd, R, a, e->explicit_law ? NULL : A) < 0) return -1;
    split(A, tau, qd, a, e->feb.buf, e->fib.buf);
    memcpy(e->xdb.buf, Xd, 6 * sizeof(double));
    double ref[18];
    stage_precession(e->traj.buf, t, ref);
    memcpy(e->guess_ref, ref + 6, 6 * sizeof(double));
    memcpy(e->tub.buf, tau, 6 * sizeof(double));
    return 0;
}

/* start(t): the first stage at the state y in the shared buffer */
static PyObject *Engine_start(EngineObject *e, PyObject *args) {
    double t, ref[18], tau[6], v[NV], qd[NQ], X[6], Xd[6], R[9];
    if (!ready(e) || !PyArg_ParseTuple(args, "d", &t)) return NULL;
    if (!finite_args("start", 1, &t, (int[]){0})) return NULL;
    stage_precession(e->traj.buf, t, ref);
    e->stage.t = t;
    int rc = stage_evaluate(&e->stage, ref, e->yb.buf, tau, v, qd, X, Xd, R);
    if (rc == -2) return NULL;
    if (rc < 0) return PyBool_FromLong(0);
    if (first_stage(e, t, tau, v, qd, X, Xd, R) < 0) return NULL;
    e->t = t;
    e->has_prev = 0;
    return PyBool_FromLong(1);
}

/* One try of a step of size h from (t, y): the new state (not projected) in yn, the last
 * stage's tau, v, qd, X, Xd, R, and the error norm (inf when an implicit stage failed). */
static int try_step(EngineObject *e, double t, double h, double *yn, double *tau, double *v,
                    double *qd, double *X, double *Xd, double *R, double *err) {
    int s = e->s;
    double FE[MAX_STAGES][NY], FI[MAX_STAGES][NY], r[NY], ref[18], a[6];
    const double *y = e->yb.buf, *A = e->Ab.buf;
    memcpy(FE[0], e->feb.buf, NY * sizeof(double));
    memcpy(FI[0], e->fib.buf, NY * sizeof(double));
    double *guess = e->xdb.buf;
    for (int i = 1; i < s; i++) {
        for (int k = 0; k < NY; k++) {
            double acc = 0.0;
            for (int j = 0; j < i; j++)
                acc += e->AE[i * s + j] * FE[j][k] + e->AI[i * s + j] * FI[j][k];
            r[k] = y[k] + h * acc;
        }
        double ti = t + e->c[i] * h;
        stage_precession(e->traj.buf, ti, ref);
        /* Newton's guess: the last rates solved for, moved as the reference moved since */
        for (int k = 0; k < 6; k++) Xd[k] = guess[k] + ref[6 + k] - e->guess_ref[k];
        e->stage.t = ti;
        int it = stage_implicit(&e->stage, ref, r, h * e->AI[i * s + i], A, Xd, yn, tau, v, qd,
                                X, R);
        if (it == -2) return -1; /* the called law raised: the exception goes up */
        if (it < 0) {
            *err = INFINITY;
            return 0;
        }
        memcpy(guess, Xd, 6 * sizeof(double));
        memcpy(e->guess_ref, ref + 6, 6 * sizeof(double));
        e->newton += it;
        e->solves++;
        if (i < s - 1) {
            if (plant(e, ti, yn, v, tau, X, Xd, R, a, NULL) < 0) return -1;
            split(A, tau, qd, a, FE[i], FI[i]);
        }
    }
    double m = 0.0;
    for (int k = e->project ? 18 : 0; k < NQ; k++) {
        double acc = 0.0;
        for (int j = 0; j < s - 1; j++) acc += e->eb[j] * FE[j][k];
        acc = fabs(h * acc);
        if (acc > m || isnan(acc)) m = isnan(acc) ? INFINITY : acc;
    }
    *err = m;
    return 0;
}

/* One accepted step of the shared state from e->t, projected onto the loops, and the first
 * stage of the next. 1, 0 when the step size fell below 1e-12 s, -1 with an exception. */
static int step(EngineObject *e, double *h, double tol, double hmax, double safety,
                double grow, double shrink, double *err) {
    double yn[NY], tau[6], v[NV], qd[NQ], X[6], Xd[6], R[9], fac = 0.0, t = e->t;
    for (;;) {
        if (try_step(e, t, *h, yn, tau, v, qd, X, Xd, R, err) < 0) return -1;
        fac = *err > 0 ? safety * pow(tol / *err, 1.0 / e->order) : grow;
        if (*err <= tol) break;
        e->rejected++;
        double lo = fac < 0.5 ? fac : 0.5;
        *h = *h * (shrink > lo ? shrink : lo);
        if (*h < 1e-12) return 0;
    }
    double *y = e->yb.buf, *fe = e->feb.buf, *fi = e->fib.buf, drift;
    e->t0 = t;
    memcpy(e->y0, y, sizeof e->y0);
    for (int k = 0; k < NY; k++) e->f0[k] = fe[k] + fi[k];
    memcpy(e->tau0, e->tub.buf, sizeof e->tau0);
    e->has_prev = 1;
    if (e->project) {
        drift = closure_close(e->geometry.buf, yn, y);
        memcpy(y + NQ, yn + NQ, 6 * sizeof(double));
    } else {
        double tmp[NQ];
        drift = closure_close(e->geometry.buf, yn, tmp);
        memcpy(y, yn, NY * sizeof(double));
    }
    if (drift > e->drift_max || isnan(drift)) e->drift_max = isnan(drift) ? INFINITY : drift;
    e->steps++;
    if (*h < e->h_min) e->h_min = *h;
    if (*h > e->h_max) e->h_max = *h;
    e->t = t + *h;
    double h_next = *h * (grow < fac ? grow : fac);
    *h = h_next > hmax ? hmax : h_next;
    if (first_stage(e, e->t, tau, v, qd, X, Xd, R) < 0) return -1;
    return 1;
}

/* advance_to(t_out, h, tolerance, max_step, safety, grow, shrink, y_out, tau_out, kin) ->
 * (h_next, ok, err): steps until the state's time reaches t_out, then the state and the
 * forces at t_out into y_out and tau_out: the cubic Hermite interpolant of the last step's
 * ends and derivatives for y, linear for the forces (as DenseOutput.state_at and
 * companion_at); with projection on, its legs re-closed on the mantle. kin (49) receives
 * X, Xd, the tree velocity v, the loop residual of y_out [m], the external load on X and the
 * bed's part of it [N, N m]. ok False: the step size fell below 1e-12 s. */
/* the body of advance_to: 1, 0 when the step size fell below 1e-12 s (y, tau, kin then at
 * the state reached), -1 with an exception */
static int advance_one(EngineObject *e, double t_out, double *h, double tol, double hmax,
                       double safety, double grow, double shrink, double *y, double *tau,
                       double *kin, double *err) {
    double eps = 1e-12 * (fabs(t_out) > 1.0 ? fabs(t_out) : 1.0);
    int ok = 1;
    while (e->t < t_out - eps) {
        int rc = step(e, h, tol, hmax, safety, grow, shrink, err);
        if (rc < 0) return -1;
        if (rc == 0) { ok = 0; break; }
    }
    const double *y1 = e->yb.buf, *t1 = e->tub.buf;
    if (!ok || e->t - t_out <= eps || !e->has_prev) {
        memcpy(y, y1, NY * sizeof(double));
        memcpy(tau, t1, 6 * sizeof(double));
    } else {
        const double *fe = e->feb.buf, *fi = e->fib.buf;
        double hh = e->t - e->t0, s = (t_out - e->t0) / hh, s2 = s * s, s3 = s2 * s;
        double a = 2 * s3 - 3 * s2 + 1, b = s3 - 2 * s2 + s, c = 3 * s2 - 2 * s3, d = s3 - s2;
        for (int k = 0; k < NY; k++)
            y[k] = a * e->y0[k] + b * hh * e->f0[k] + c * y1[k] + d * hh * (fe[k] + fi[k]);
        for (int i = 0; i < 6; i++) tau[i] = (1 - s) * e->tau0[i] + s * t1[i];
        if (e->project) {
            double q[NQ];
            closure_close(e->geometry.buf, y, q);
            memcpy(y, q, NQ * sizeof(double));
        }
    }
    Stage kinematic = e->stage;
    double tau_unused[6], qd[NQ], R[9];
    kinematic.law = NULL;
    kinematic.call = NULL;
    stage_evaluate(&kinematic, NULL, y, tau_unused, kin + 12, qd, kin, kin + 6, R);
    kin[36] = closure_drift(e->geometry.buf, y, y + 18, R);
    loads(e, t_out, kin, kin + 6, kin + 37, kin + 43);
    return ok;
}

static PyObject *Engine_advance_to(EngineObject *e, PyObject *args) {
    double t_out, h, tol, hmax, safety, grow, shrink, err = 0.0;
    Py_buffer yo, to, ko;
    if (!ready(e) || !PyArg_ParseTuple(args, "dddddddO&O&O&", &t_out, &h, &tol, &hmax, &safety, &grow, &shrink, f64_out, &yo, f64_out, &to, f64_out, &ko))
        return NULL;
    PyObject *ret = NULL;
    double vals[7] = {t_out, h, tol, hmax, safety, grow, shrink};
    if (!finite_args("advance_to", 7, vals, (int[]){0, 1, 1, 1, 1, 1, 1})) goto done;
    if (!need_len(&yo, NY, "y_out") || !need_len(&to, 6, "tau_out") || !need_len(&ko, 49, "kin"))
        goto done;
    int ok = advance_one(e, t_out, &h, tol, hmax, safety, grow, shrink, yo.buf, to.buf, ko.buf,
                         &err);
    if (ok < 0) goto done;
    ret = Py_BuildValue("(dOd)", h, ok ? Py_True : Py_False, err);
done:
    PyBuffer_Release(&yo);
    PyBuffer_Release(&to);
    PyBuffer_Release(&ko);
    return ret;
}

/* advance_many(times, h, tolerance, max_step, safety, grow, shrink, Y, TAU, KIN, DRIFT) ->
 * (h_next, done, ok, err): advance_to at each of the n output times in turn (increasing),
 * row k of Y (n x NY), TAU (n x 6), KIN (n x 49) receiving its outputs and DRIFT[k] the
 * largest loop drift of the steps ended on the way to it (each row as one advance_to call
 * and the statistics() call after it would give). done: the rows filled; ok False: the step
 * size fell below 1e-12 s on the way to row done - 1 (its row holds the state reached). */
static PyObject *Engine_advance_many(EngineObject *e, PyObject *args) {
    double h, tol, hmax, safety, grow, shrink, err = 0.0;
    Py_buffer tb, yo, to, ko, dr;
    if (!ready(e) || !PyArg_ParseTuple(args, "O&ddddddO&O&O&O&", f64_in, &tb, &h, &tol, &hmax, &safety, &grow, &shrink, f64_out, &yo, f64_out, &to, f64_out, &ko, f64_out, &dr))
        return NULL;
    PyObject *ret = NULL;
    Py_ssize_t n = tb.len / (Py_ssize_t)sizeof(double), done = 0;
    double vals[6] = {h, tol, hmax, safety, grow, shrink};
    if (!finite_args("advance_many", 6, vals, (int[]){1, 1, 1, 1, 1, 1})) goto done;
    if (!need_len(&yo, n * NY, "Y") || !need_len(&to, n * 6, "TAU") || !need_len(&ko, n * 49, "KIN")
        || !need_len(&dr, n, "DRIFT"))
        goto done;
    const double *times = tb.buf;
    for (Py_ssize_t k = 0; k < n; k++)
        if (!isfinite(times[k]) || (k > 0 && !(times[k] > times[k - 1]))) {
            PyErr_SetString(PyExc_ValueError, "Engine.advance_many: the times must be finite "
                                              "and increasing");
            goto done;
        }
    int ok = 1;
    for (Py_ssize_t k = 0; k < n && ok; k++) {
        ok = advance_one(e, times[k], &h, tol, hmax, safety, grow, shrink,
                         (double *)yo.buf + k * NY, (double *)to.buf + 6 * k,
                         (double *)ko.buf + 49 * k, &err);
        if (ok < 0) goto done;
        ((double *)dr.buf)[k] = e->drift_max;
        e->drift_max = 0.0;
        done = k + 1;
    }
    ret = Py_BuildValue("(dnOd)", h, done, ok ? Py_True : Py_False, err);
done:
    PyBuffer_Release(&tb); PyBuffer_Release(&yo); PyBuffer_Release(&to);
    PyBuffer_Release(&ko); PyBuffer_Release(&dr);
    return ret;
}

/* statistics() -> (time, steps, rejected, h_min, h_max, largest drift, evaluations, newton
 * iterations, implicit solves), all since the engine was made (the drift since the last
 * call, which resets it) */
static PyObject *Engine_statistics(EngineObject *e, PyObject *noargs) {
    if (!ready(e)) return NULL;
    PyObject *r = Py_BuildValue("(dlldddlll)", e->t, e->steps, e->rejected, e->h_min, e->h_max,
                                e->drift_max, e->evaluations, e->newton, e->solves);
    e->drift_max = 0.0;
    return r;
}

/* -- held forces --------------------------------------------------------------------- */
static const double GAUSS[2] = {0.21132486540518713, 0.7886751345948129}; /* ½ ∓ ½/√3 */

static void held_twist(EngineObject *e, const double *q, const double *R, const double *w,
                       double *out) {
    stage_twist_rates(&e->stage, q, R, w, out);
}

static void held_next_size(Held *h, double est) {
    double fac = 2.0;
    if (est > 0) {
        fac = 0.9 * pow(h->tol / est, 1.0 / 3.0);
        fac = fac < 0.25 ? 0.25 : fac > 2.0 ? 2.0 : fac;
    }
    double want = h->H * fac;
    if (want > h->longest) want = h->longest;
    double g = h->g;
    if (want >= g) {
        h->H = g * floor(want / g + 1e-9);
    } else {
        double k = h->t / g, rest;
        rest = k - floor(k + 1e-6) > 1e-6 ? (floor(k + 1e-6) + 1 - k) * g : g;
        if (rest > g * (1 + 1e-6)) rest = g;
        double n = ceil(rest / want - 1e-9);
        h->H = rest / (n > 1 ? n : 1);
    }
}

/* open a step at (h->t, y): one plant evaluation; the step size from the last step's error */
static int held_open(EngineObject *e, const double *y) {
    Held *h = &e->held;
    double tau[6] = {0}, v[NV], X[6], Xd[6], zero[6] = {0};
    Stage kin = e->stage;
    kin.call = NULL;
    kin.law = NULL;
    stage_evaluate(&kin, NULL, y, tau, v, h->qd, X, Xd, h->R);
    if (plant(e, h->t, y, v, zero, X, Xd, h->R, h->alpha, h->A) < 0) return -1;
    const double *q = y, *vm = y + NQ;
    if (!h->has_last) {
        memset(h->da, 0, sizeof h->da);
        memset(h->dA, 0, sizeof h->dA);
        memset(h->kappa, 0, sizeof h->kappa);
    } else {
        double H0 = h->H0, dvm[6], r1[NQ], r2[NQ], r3[NQ], w[6], dv[6];
        for (int i = 0; i < 6; i++) h->da[i] = (h->alpha[i] - h->a0[i]) / H0;
        for (int i = 0; i < 36; i++) h->dA[i] = (h->A[i] - h->A0[i]) / H0;
        for (int i = 0; i < 6; i++) dvm[i] = vm[i] - h->vm0[i];
        held_twist(e, q, h->R, dvm, r1);
        for (int k = 0; k < NQ; k++) h->kappa[k] = (h->qd[k] - h->qd0[k] - r1[k]) / H0;
        double est = 0.0;
        for (int i = 0; i < 6; i++) {
            double at = 0.0;
            for (int j = 0; j < 6; j++)
                at += (h->A[6 * i + j] - h->A0[6 * i + j] - H0 * h->dA0[6 * i + j])
                      * (h->T0[j] / H0);
            dv[i] = 0.5 * H0 * ((h->alpha[i] - h->a0[i] - H0 * h->da0[i]) + at);
            double m = H0 * fabs(dv[i]);
            if (m > est) est = m;
        }
        held_twist(e, q, h->R, h->vm0, r1);
        for (int i = 0; i < 6; i++) w[i] = h->W0[i] / H0;
        held_twist(e, q, h->R, w, r2);
        held_twist(e, h->q0, h->R0, w, r3);
        for (int k = 18; k < NQ; k++) {
            double dq = 0.5 * H0 * (r1[k] - h->qd0[k] - H0 * h->kappa0[k]) + r2[k] - r3[k];
            if (fabs(dq) > est) est = fabs(dq);
        }
        held_next_size(h, est);
    }
    h->t0 = h->t;
    memcpy(h->y0, y, sizeof h->y0);
    h->s = 0.0;
    h->Hs = h->H;
    memset(h->V, 0, sizeof h->V); memset(h->D, 0, sizeof h->D);
    memset(h->T, 0, sizeof h->T); memset(h->W, 0, sizeof h->W);
    h->open = 1;
    return 0;
}

/* held_reset(t, piece, longest, tolerance): start from the shared state y at t */
static PyObject *Engine_held_reset(EngineObject *e, PyObject *args) {
    Held *h = &e->held;
    double t, g, longest, tol;
    if (!ready(e) || !PyArg_ParseTuple(args, "dddd", &t, &g, &longest, &tol)) return NULL;
    double vals[4] = {t, g, longest, tol};
    if (!finite_args("held_reset", 4, vals, (int[]){0, 1, 1, 1})) return NULL;
    memset(h, 0, sizeof *h);
    h->g = g; h->longest = longest; h->tol = tol; h->t = t;
    h->H = g < longest ? g : longest;
    h->h_min = INFINITY;
    Py_RETURN_NONE;
}

/* held_advance(t_end, t0, start, command, rate, limit, y_out) -> (largest drift of the steps
 * ended, steps, h_min, h_max, plant evaluations so far): the shared state y to t_end under the actuators' force clip(c + (s - c) e^{-r(t -
 * t0)}, ±limit) (rate <= 0: c; limit <= 0: no clip); y_out the state at t_end on the loops */
/* the shared state y to t_end under the force clip(c + (s - c) e^{-r(t - ta)}, ±limit)
 * (rate <= 0: c; limit <= 0: no clip); *drift the largest loop drift of the steps ended */
static int held_run(EngineObject *e, double t_end, double ta, const double *st,
                    const double *cm, double rate, double limit, double *drift) {
    Held *h = &e->held;
    double *y = e->yb.buf, drift_max = 0.0;
    double eps = 1e-12 * (fabs(t_end) > 1.0 ? fabs(t_end) : 1.0);
    while (h->t < t_end - eps) {
        if (!h->open && held_open(e, y) < 0) return -1;
        double H = h->Hs, end = h->t0 + H < t_end ? h->t0 + H : t_end;
        double a = h->s, b = end - h->t0, hh = b - a, dV[6] = {0}, dD[6] = {0};
        for (int gi = 0; gi < 2; gi++) {
            double u = a + GAUSS[gi] * hh, tau[6];
            double f = rate > 0 ? exp(-rate * (h->t0 + u - ta)) : 0.0;
            for (int i = 0; i < 6; i++) {
                tau[i] = cm[i] + (st[i] - cm[i]) * f;
                if (limit > 0) tau[i] = tau[i] > limit ? limit : tau[i] < -limit ? -limit : tau[i];
            }
            for (int i = 0; i < 6; i++) {
                double acc = h->alpha[i] + u * h->da[i];
                for (int j = 0; j < 6; j++) acc += (h->A[6 * i + j] + u * h->dA[6 * i + j]) * tau[j];
                dV[i] += 0.5 * hh * acc;
                dD[i] += 0.5 * hh * (b - u) * acc;
                h->T[i] += 0.5 * hh * tau[i];
            }
        }
        for (int i = 0; i < 6; i++) {
            h->D[i] = h->D[i] + hh * h->V[i] + dD[i];
            h->W[i] += hh * (a + 0.5 * hh) * (h->V[i] + 0.5 * dV[i]);
            h->V[i] += dV[i];
        }
        h->s = b;
        h->t = end;
        int done_ = fabs(b - H) <= 1e-12 * (H > 1.0 ? H : 1.0);
        double yn[NY], r[NQ], s = h->s;
        memcpy(yn, h->y0, sizeof yn);
        held_twist(e, h->y0, h->R, h->D, r);
        for (int k = done_ ? 0 : 18; k < NQ; k++)
            yn[k] += s * h->qd[k] + 0.5 * s * s * h->kappa[k] + r[k];
        for (int i = 0; i < 6; i++) yn[NQ + i] += h->V[i];
        double dr = closure_close(e->geometry.buf, yn, y);
        memcpy(y + NQ, yn + NQ, 6 * sizeof(double));
        if (done_) {
            if (dr > drift_max || isnan(dr)) drift_max = isnan(dr) ? INFINITY : dr;
            h->H0 = H;
            memcpy(h->a0, h->alpha, sizeof h->a0); memcpy(h->A0, h->A, sizeof h->A0);
            memcpy(h->qd0, h->qd, sizeof h->qd0); memcpy(h->vm0, h->y0 + NQ, sizeof h->vm0);
            memcpy(h->da0, h->da, sizeof h->da0); memcpy(h->dA0, h->dA, sizeof h->dA0);
            memcpy(h->T0, h->T, sizeof h->T0); memcpy(h->q0, h->y0, sizeof h->q0);
            memcpy(h->R0, h->R, sizeof h->R0); memcpy(h->W0, h->W, sizeof h->W0);
            memcpy(h->kappa0, h->kappa, sizeof h->kappa0);
            h->has_last = 1;
            h->open = 0;
            h->steps++;
            if (H < h->h_min) h->h_min = H;
            if (H > h->h_max) h->h_max = H;
        }
    }
    *drift = drift_max;
    return 0;
}

/* held_advance(t_end, t0, start, command, rate, limit, y_out) -> (largest drift of the steps
 * ended, steps, h_min, h_max, plant evaluations so far): the shared state y to t_end under
 * the actuators' force (held_run); y_out the state at t_end on the loops */
static PyObject *Engine_held_advance(EngineObject *e, PyObject *args) {
    Held *h = &e->held;
    double t_end, ta, rate, limit, drift;
    Py_buffer sb, cb, yo;
    if (!ready(e) || !PyArg_ParseTuple(args, "ddO&O&ddO&", &t_end, &ta, f64_in, &sb, f64_in, &cb, &rate, &limit, f64_out, &yo))
        return NULL;
    PyObject *ret = NULL;
    if (!need_len(&sb, 6, "start") || !need_len(&cb, 6, "command") || !need_len(&yo, NY, "y_out"))
        goto done;
    double vals[2] = {t_end, ta};
    if (!finite_args("held_advance", 2, vals, (int[]){0, 0})) goto done;
    if (!(h->g > 0)) {
        PyErr_SetString(PyExc_RuntimeError, "Engine.held_advance: call held_reset first");
        goto done;
    }
    if (held_run(e, t_end, ta, sb.buf, cb.buf, rate, limit, &drift) < 0) goto done;
    memcpy(yo.buf, e->yb.buf, NY * sizeof(double));
    ret = Py_BuildValue("(dlddl)", drift, h->steps, h->h_min, h->h_max, e->evaluations);
done:
    PyBuffer_Release(&sb); PyBuffer_Release(&cb); PyBuffer_Release(&yo);
    return ret;
}

/* held_statistics() -> (steps, h_min, h_max, evaluations) */
static PyObject *Engine_held_statistics(EngineObject *e, PyObject *noargs) {
    if (!ready(e)) return NULL;
    return Py_BuildValue("(lddl)", e->held.steps, e->held.h_min, e->held.h_max, e->evaluations);
}

/* -- a digital controller on the exact state ----------------------------------------- */
/* digital_reset(every, delay, rate, limit, t0, start, applied, queue): the controller's state
 * after its first sample (queue: the delay line's d commands, oldest first) */
static PyObject *Engine_digital_reset(EngineObject *e, PyObject *args) {
    Digital *D = &e->digital;
    int every, d;
    double rate, limit, t0;
    Py_buffer sb, ab, qb;
    if (!ready(e) || !PyArg_ParseTuple(args, "iidddO&O&O&", &every, &d, &rate, &limit, &t0, f64_in, &sb, f64_in, &ab, f64_in, &qb))
        return NULL;
    PyObject *ret = NULL;
    if (every < 1 || d < 0 || d > DIGITAL_MAX_DELAY) {
        PyErr_Format(PyExc_ValueError, "digital_reset: every >= 1 and 0 <= delay <= %d",
                     DIGITAL_MAX_DELAY);
        goto done;
    }
    if (!need_len(&sb, 6, "start") || !need_len(&ab, 6, "applied") || !need_len(&qb, 6 * d, "queue"))
        goto done;
    memset(D, 0, sizeof *D);
    D->every = every; D->d = d; D->rate = rate; D->limit = limit; D->t0 = t0;
    memcpy(D->start, sb.buf, sizeof D->start);
    memcpy(D->applied, ab.buf, sizeof D->applied);
    if (d > 0) memcpy(D->ring, qb.buf, 6 * d * sizeof(double));
    ret = Py_None;
    Py_INCREF(ret);
done:
    PyBuffer_Release(&sb); PyBuffer_Release(&ab); PyBuffer_Release(&qb);
    return ret;
}

/* digital_advance(t, piece, pieces, y_out) -> (drift, steps, h_min, h_max, evaluations,
 * samples, status): `pieces` pieces of the held-force plant from t, each `piece` [s] long, the
 * controller sampling at the end of every `every`-th piece (the exact state and the engine's law, or the compiled chain on its
 * readings); status 0, or the CHAIN_E_* of the sample that failed (the law's singular
 * Jacobian: CHAIN_E_SINGULAR), which ends the call there */
static PyObject *Engine_digital_advance(EngineObject *e, PyObject *args) {
    Digital *D = &e->digital;
    Held *h = &e->held;
    double t, g;
    int pieces;
    Py_buffer yo;
    if (!ready(e) || !PyArg_ParseTuple(args, "ddiO&", &t, &g, &pieces, f64_out, &yo)) return NULL;
    PyObject *ret = NULL;
    if (!need_len(&yo, NY, "y_out")) goto done;
    double vals[2] = {t, g};
    if (!finite_args("digital_advance", 2, vals, (int[]){0, 1})) goto done;
    if (pieces < 1) {
        PyErr_SetString(PyExc_ValueError, "Engine.digital_advance: pieces must be >= 1");
        goto done;
    }
    if (!(h->g > 0) || D->every < 1) {
        PyErr_SetString(PyExc_RuntimeError,
                        "Engine.digital_advance: call held_reset and digital_reset first");
        goto done;
    }
    double drift = 0.0;
    int status = CHAIN_OK;
    for (int j = 0; j < pieces; j++) {
        /* the times as the Python loop computes them: piece j ends at (t + j g) + g, a sample
         * there is at t + (j + 1) g (the two may differ in the last bit) */
        double dr, te = t + (j + 1) * g;
        if (held_run(e, (t + j * g) + g, D->t0, D->start, D->applied, D->rate, D->limit, &dr) < 0)
            goto done;
        if (dr > drift || isnan(dr)) drift = isnan(dr) ? INFINITY : dr;
        if (++D->pieces < D->every) continue;
        D->pieces = 0;
        double R[9], ref[18], tau[6], applied[6], lag = D->rate > 0 ? exp(-D->rate * (te - D->t0)) : 0;
        if (D->chain > 0) {
            /* a sample at te: the readings (as EncoderSensor.quantise: round((l + offset) / r)
             * r, half to even; or the exact pose), the compiled chain (its observer, law,
             * bed model and delay line), the actuators */
            const double *y = e->yb.buf;
            double rd[6], Xd_[6];
            if (D->encoders)
                for (int i = 0; i < 6; i++)
                    rd[i] = nearbyint((y[D->legq[i]] + D->offsets[i]) / D->resolution) * D->resolution;
            else
                stage_readout(y, rd, R, Xd_);
            memcpy(D->reading, rd, sizeof rd);
            int st = crusher_chain_step(D->chain, te, rd, tau);
            if (st < 0) {
                status = st;
                break;
            }
            if (st > D->iterations_max) D->iterations_max = st;
            memcpy(D->command, tau, sizeof tau);
            crusher_chain_state(D->chain, D->X, D->Xd, D->f, applied);
        } else {
        /* a sample at te: the exact state, the law, the delay line, the actuators */
        stage_readout(e->yb.buf, D->X, R, D->Xd);
        stage_precession(e->traj.buf, te, ref);
        if (e->stage.law == NULL) { /* a called law samples in Python, not here */
            status = CHAIN_E_ARGUMENT;
            break;
        }
        if (law_linearize(&e->stage.model, e->stage.law, D->X, D->Xd, ref, tau, NULL, NULL) < 0) {
            status = CHAIN_E_SINGULAR;
            break;
        }
        memcpy(D->command, tau, sizeof tau);
        if (D->d == 0) {
            memcpy(applied, tau, sizeof applied);
        } else {
            memcpy(applied, D->ring + 6 * D->head, sizeof applied);
            memcpy(D->ring + 6 * D->head, tau, sizeof tau);
            D->head = (D->head + 1) % D->d;
        }
        }
        /* the lag starts from where it has got to (unclipped), or at once without one */
        for (int i = 0; i < 6; i++)
            D->start[i] = D->rate > 0 ? D->applied[i] + (D->start[i] - D->applied[i]) * lag
                                      : applied[i];
        memcpy(D->applied, applied, sizeof applied);
        D->t0 = te;
        D->samples++;
    }
    memcpy(yo.buf, e->yb.buf, NY * sizeof(double));
    ret = Py_BuildValue("(dlddlli)", drift, h->steps, h->h_min, h->h_max, e->evaluations,
                        D->samples, status);
done:
    PyBuffer_Release(&yo);
    return ret;
}

/* digital_chain(handle, encoders, resolution, offsets, legs): after digital_reset, the
 * compiled chain `handle` samples instead of the engine's law, reading the legs (y[legs[i]],
 * float64 indices) through noise-free encoders of `resolution` [m] with zero `offsets` [m]
 * (6), or the exact pose when `encoders` is 0 */
static PyObject *Engine_digital_chain(EngineObject *e, PyObject *args) {
    Digital *D = &e->digital;
    int handle, encoders;
    double res;
    Py_buffer ob, lb;
    if (!ready(e) || !PyArg_ParseTuple(args, "iidO&O&", &handle, &encoders, &res, f64_in, &ob, f64_in, &lb))
        return NULL;
    PyObject *ret = NULL;
    if (!need_len(&ob, 6, "offsets") || !need_len(&lb, 6, "legs")) goto done;
    if (crusher_chain_state(handle, NULL, NULL, NULL, NULL) != CHAIN_OK) {
        PyErr_Format(PyExc_ValueError, "digital_chain: %d is not a compiled controller", handle);
        goto done;
    }
    if (encoders && !(isfinite(res) && res > 0)) {
        PyErr_SetString(PyExc_ValueError, "digital_chain: the resolution must be finite and > 0");
        goto done;
    }
    const double *off = ob.buf, *legs = lb.buf;
    for (int i = 0; i < 6; i++) {
        if (!isfinite(off[i]) || !(legs[i] >= 0 && legs[i] < NQ) || legs[i] != (int)legs[i]) {
            PyErr_SetString(PyExc_ValueError, "digital_chain: offsets must be finite and legs "
                                              "indices of q");
            goto done;
        }
        D->offsets[i] = off[i];
        D->legq[i] = (int)legs[i];
    }
    D->chain = handle;
    D->encoders = encoders != 0;
    D->resolution = res;
    D->iterations_max = 0;
    ret = Py_None;
    Py_INCREF(ret);
done:
    PyBuffer_Release(&ob); PyBuffer_Release(&lb);
    return ret;
}

/* digital_state() -> (command, X, Xd, applied, start, t0, reading, f, iterations_max): the
 * last sample's, for the record (reading, f: the compiled chain's; zeros otherwise) */
static PyObject *Engine_digital_state(EngineObject *e, PyObject *noargs) {
    if (!ready(e)) return NULL;
    Digital *D = &e->digital;
    PyObject *out = PyTuple_New(9);
    const double *v[7] = {D->command, D->X, D->Xd, D->applied, D->start, D->reading, D->f};
    for (int k = 0; k < 7; k++) {
        PyObject *l = PyTuple_New(6);
        for (int i = 0; i < 6; i++) PyTuple_SET_ITEM(l, i, PyFloat_FromDouble(v[k][i]));
        PyTuple_SET_ITEM(out, k < 5 ? k : k + 1, l);
    }
    PyTuple_SET_ITEM(out, 5, PyFloat_FromDouble(D->t0));
    PyTuple_SET_ITEM(out, 8, PyLong_FromLong(D->iterations_max));
    return out;
}

static void Engine_dealloc(EngineObject *e) {
    Py_buffer *bufs[] = {&e->geometry, &e->model, &e->law, &e->traj, &e->bed, &e->qb, &e->vb,
                         &e->taub, &e->yb, &e->feb, &e->fib, &e->Ab, &e->xdb, &e->tub,
                         &e->lX, &e->lXd, &e->lref, &e->ltau, &e->ldtau};
    for (size_t i = 0; i < sizeof bufs / sizeof bufs[0]; i++)
        if (bufs[i]->obj) PyBuffer_Release(bufs[i]);
    Py_XDECREF(e->lawfn);
    Py_XDECREF(e->cd);
    Py_XDECREF(e->cd_args);
    Py_XDECREF(e->solve);
    Py_XDECREF(e->unit);
    Py_TYPE(e)->tp_free((PyObject *)e);
}

static int get(PyObject *o, Py_buffer *b, Py_ssize_t n, const char *what, int writable) {
    return get_f64(o, b, writable, what) && need_len(b, n, what);
}

/* Engine(geometry, lagrange_params, law, precession, tableau, order, cd, cd_args, solve, unit,
 *        row0, actuators, disturbance or None, bed or None, ramp, project, state)
 * tableau = (AE, AI, c, eb) flattened (s*s, s*s, s, s); cd_args = (model, data, q, v, tau,
 * cms, cds, prox) with q, v, tau arrays the engine writes; state = (y, fE, fI, A, Xd, tau) */
static int Engine_init(EngineObject *e, PyObject *args, PyObject *kwds) {
    PyObject *geo, *par, *law, *trj, *tab, *cd, *cda, *solve, *unit, *act, *dist, *bed, *state;
    Py_ssize_t row0;
    int order, project;
    if (e->ready || e->geometry.obj) {
        PyErr_SetString(PyExc_RuntimeError, "Engine: already initialised");
        return -1;
    }
    if (!PyArg_ParseTuple(args, "OOOOOiOO!OOnOOOdpO!", &geo, &par, &law, &trj, &tab, &order, &cd, &PyTuple_Type, &cda, &solve, &unit, &row0, &act, &dist, &bed, &e->ramp, &project, &PyTuple_Type, &state))
        return -1;
    if (!get(geo, &e->geometry, CLOSURE_NGEOM, "geometry", 0)
        || !get(par, &e->model, LAGRANGE_NPARAM, "params", 0)
        || !get(trj, &e->traj, STAGE_NTRAJ, "precession", 0))
        return -1;
    e->stage.geometry = e->geometry.buf;
    lagrange_unpack(e->model.buf, &e->stage.model);
    if (PyTuple_Check(law)) { /* (fn, X, Xd, ref, tau, dtau, implicit): a called law */
        int implicit;
        PyObject *fn, *bx, *bxd, *bref, *btau, *bdtau;
        if (!PyArg_ParseTuple(law, "OOOOOOp", &fn, &bx, &bxd, &bref, &btau, &bdtau, &implicit))
            return -1;
        if (!PyCallable_Check(fn)) {
            PyErr_SetString(PyExc_ValueError, "Engine: a called law needs a callable fn");
            return -1;
        }
        if (!get(bx, &e->lX, 6, "law X", 1) || !get(bxd, &e->lXd, 6, "law Xd", 1)
            || !get(bref, &e->lref, 18, "law ref", 1) || !get(btau, &e->ltau, 6, "law tau", 1)
            || !get(bdtau, &e->ldtau, 36, "law dtau", 1))
            return -1;
        Py_INCREF(fn);
        e->lawfn = fn;
        e->stage.law = NULL;
        e->stage.call = call_law;
        e->stage.ctx = e;
        e->stage.implicit = implicit;
        e->explicit_law = !implicit;
    } else {
        if (!get_f64(law, &e->law, 0, "law") || !law_ok(e->law.buf, e->law.len / 8)) return -1;
        memcpy(e->lawc, e->law.buf, e->law.len); /* a copy: the caller's array may change */
        e->stage.law = e->lawc;
    }
    /* the tableau */
    if (!PyTuple_Check(tab) || PyTuple_GET_SIZE(tab) != 4) {
        PyErr_SetString(PyExc_ValueError, "Engine: tableau must be (AE, AI, c, eb)");
        return -1;
    }
    Py_buffer tb[4];
    for (int k = 0; k < 4; k++)
        if (!get_f64(PyTuple_GET_ITEM(tab, k), &tb[k], 0, "tableau")) {
            for (int j = 0; j < k; j++) PyBuffer_Release(&tb[j]);
            return -1;
        }
    int s = (int)(tb[2].len / 8), ok = s >= 2 && s <= MAX_STAGES && tb[0].len == 8 * s * s
                                       && tb[1].len == 8 * s * s && tb[3].len == 8 * s;
    if (ok) {
        e->s = s;
        memcpy(e->AE, tb[0].buf, 8 * s * s);
        memcpy(e->AI, tb[1].buf, 8 * s * s);
        memcpy(e->c, tb[2].buf, 8 * s);
        memcpy(e->eb, tb[3].buf, 8 * s);
    }
    for (int k = 0; k < 4; k++) PyBuffer_Release(&tb[k]);
    if (!ok || order < 1) {
        PyErr_SetString(PyExc_ValueError, "Engine: a tableau of 2 to 8 stages and order >= 1");
        return -1;
    }
    e->order = order;
    /* the plant */
    if (PyTuple_GET_SIZE(cda) != 8 || !PyCallable_Check(cd) || !PyCallable_Check(solve)) {
        PyErr_SetString(PyExc_ValueError, "Engine: cd(model, data, q, v, tau, cms, cds, prox)");
        return -1;
    }
    if (!get(PyTuple_GET_ITEM(cda, 2), &e->qb, NQ, "q", 1)
        || !get(PyTuple_GET_ITEM(cda, 3), &e->vb, NV, "v", 1)
        || !get(PyTuple_GET_ITEM(cda, 4), &e->taub, NV, "tau", 1))
        return -1;
    Py_INCREF(cd); e->cd = cd;
    Py_INCREF(cda); e->cd_args = cda;
    Py_INCREF(solve); e->solve = solve;
    Py_INCREF(unit); e->unit = unit;
    if (row0 < 0) {
        PyErr_SetString(PyExc_ValueError, "Engine: row0 must be >= 0");
        return -1;
    }
    e->row0 = row0;
    Py_buffer ab;
    if (!get_f64(act, &ab, 0, "actuators")) return -1;
    ok = ab.len == 6 * 8;
    for (int i = 0; ok && i < 6; i++) {
        double x = ((const double *)ab.buf)[i];
        ok = x >= 0 && x < 18 && x == (int)x;
        e->act[i] = (int)x;
    }
    PyBuffer_Release(&ab);
    if (!ok) {
        PyErr_SetString(PyExc_ValueError, "Engine: actuators must be 6 leg velocity indices");
        return -1;
    }
    /* the load */
    e->has_dist = dist != Py_None;
    if (e->has_dist) {
        Py_buffer db;
        if (!get(dist, &db, 7, "disturbance", 0)) return -1;
        memcpy(e->dist, db.buf, sizeof e->dist);
        PyBuffer_Release(&db);
    }
    e->has_bed = bed != Py_None;
    if (e->has_bed) {
        if (!get_f64(bed, &e->bed, 0, "bed")) return -1;
        if (!bed_ok(e->bed.buf, e->bed.len / 8)) return -1;
        if (!(e->ramp > 0)) {
            PyErr_SetString(PyExc_ValueError, "Engine: the bed's ramp must be > 0");
            return -1;
        }
    }
    e->project = project;
    e->h_min = INFINITY;
    /* the shared state */
    if (PyTuple_GET_SIZE(state) != 6) {
        PyErr_SetString(PyExc_ValueError, "Engine: state = (y, fE, fI, A, Xd, tau)");
        return -1;
    }
    if (!get(PyTuple_GET_ITEM(state, 0), &e->yb, NY, "y", 1)
        || !get(PyTuple_GET_ITEM(state, 1), &e->feb, NY, "fE", 1)
        || !get(PyTuple_GET_ITEM(state, 2), &e->fib, NY, "fI", 1)
        || !get(PyTuple_GET_ITEM(state, 3), &e->Ab, 36, "A", 1)
        || !get(PyTuple_GET_ITEM(state, 4), &e->xdb, 6, "Xd", 1)
        || !get(PyTuple_GET_ITEM(state, 5), &e->tub, 6, "tau", 1))
        return -1;
    e->ready = 1;
    return 0;
}

/* bed_profile(times, factors): the bed's load times a piecewise-linear factor over time
 * (crusher_pin.loads.profile), times strictly increasing, factors finite and >= 0 */
static PyObject *Engine_bed_profile(EngineObject *e, PyObject *args) {
    PyObject *to, *fo;
    Py_buffer tb, fb;
    if (!PyArg_ParseTuple(args, "OO", &to, &fo)) return NULL;
    if (!get_f64(to, &tb, 0, "times")) return NULL;
    if (!get_f64(fo, &fb, 0, "factors")) {
        PyBuffer_Release(&tb);
        return NULL;
    }
    Py_ssize_t n = tb.len / (Py_ssize_t)sizeof(double);
    const double *t = tb.buf, *f = fb.buf;
    int ok = n >= 1 && n <= ENGINE_MAX_PROFILE && fb.len == tb.len && e->has_bed;
    for (Py_ssize_t i = 0; ok && i < n; i++)
        ok = isfinite(t[i]) && isfinite(f[i]) && f[i] >= 0.0 && (i == 0 || t[i] > t[i - 1]);
    if (ok) {
        memcpy(e->ptime, t, (size_t)n * sizeof(double));
        memcpy(e->pfactor, f, (size_t)n * sizeof(double));
        e->nprofile = (int)n;
    }
    PyBuffer_Release(&tb);
    PyBuffer_Release(&fb);
    if (!ok) {
        PyErr_Format(PyExc_ValueError, "bed_profile: 1 ... %d points, times increasing, factors "
                     "finite and >= 0, on an engine with a bed", ENGINE_MAX_PROFILE);
        return NULL;
    }
    Py_RETURN_NONE;
}

static PyMethodDef Engine_methods[] = {
    {"bed_profile", (PyCFunction)Engine_bed_profile, METH_VARARGS,
     "bed_profile(times, factors): the bed's load times a piecewise-linear factor over time"},
    {"start", (PyCFunction)Engine_start, METH_VARARGS,
     "start(t) -> ok: the first stage at the shared state y (False: the law is singular)."},
    {"advance_to", (PyCFunction)Engine_advance_to, METH_VARARGS,
     "advance_to(t_out, h, tolerance, max_step, safety, grow, shrink, y_out, tau_out, kin) -> "
     "(h_next, ok, err): steps past t_out; the interpolated state, forces and kinematics there."},
    {"statistics", (PyCFunction)Engine_statistics, METH_NOARGS,
     "statistics() -> (t, steps, rejected, h_min, h_max, drift since last call, evaluations, "
     "newton, solves)."},
    {"held_reset", (PyCFunction)Engine_held_reset, METH_VARARGS,
     "held_reset(t, piece, longest, tolerance): held-force steps from the shared state at t."},
    {"held_advance", (PyCFunction)Engine_held_advance, METH_VARARGS,
     "held_advance(t_end, t0, start, command, rate, limit, y_out) -> (drift, steps, h_min, h_max, "
     "evaluations): the shared state to t_end under the actuators' lagged, clipped force."},
    {"digital_reset", (PyCFunction)Engine_digital_reset, METH_VARARGS,
     "digital_reset(every, delay, rate, limit, t0, start, applied, queue): an exact-state "
     "digital controller after its first sample."},
    {"advance_many", (PyCFunction)Engine_advance_many, METH_VARARGS,
     "advance_many(times, h, tolerance, max_step, safety, grow, shrink, Y, TAU, KIN, DRIFT) -> "
     "(h_next, done, ok, err): advance_to at each output time, the rows filled in turn."},
    {"digital_advance", (PyCFunction)Engine_digital_advance, METH_VARARGS,
     "digital_advance(t, piece, pieces, y_out) -> (drift, steps, h_min, h_max, evaluations, "
     "samples, status): held-force pieces and the controller's samples from t."},
    {"digital_chain", (PyCFunction)Engine_digital_chain, METH_VARARGS,
     "digital_chain(handle, encoders, resolution, offsets, legs): the compiled chain samples "
     "(after digital_reset)."},
    {"digital_state", (PyCFunction)Engine_digital_state, METH_NOARGS,
     "digital_state() -> (command, X, Xd, applied, start, t0, reading, f, iterations_max) of "
     "the last sample."},
    {"held_statistics", (PyCFunction)Engine_held_statistics, METH_NOARGS,
     "held_statistics() -> (steps, h_min, h_max, evaluations)."},
    {NULL, NULL, 0, NULL}};

static PyTypeObject EngineType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "crusher_pin._compiled.Engine",
    .tp_doc = "Engine(...): whole adaptive IMEX steps of the closed loop, compiled.",
    .tp_basicsize = sizeof(EngineObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Engine_init,
    .tp_dealloc = (destructor)Engine_dealloc,
    .tp_methods = Engine_methods,
};

int engine_register(PyObject *m) {
    if (PyType_Ready(&EngineType) < 0) return -1;
    Py_INCREF(&EngineType);
    if (PyModule_AddObject(m, "Engine", (PyObject *)&EngineType) < 0) {
        Py_DECREF(&EngineType);
        return -1;
    }
    return 0;
}
