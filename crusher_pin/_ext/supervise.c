/* The supervisor beside the compiled controller step (supervise.h): line for line
 * crusher_pin.control.chain.supervisor.Supervisor. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "supervise.h"

#define SUP_PI 3.14159265358979323846

int sup_init(Sup *s, const double *q, long length, double rate) {
    memset(s, 0, sizeof *s);
    if (length < CHAIN_SUP_LENGTH(0)) return CHAIN_E_ARGUMENT;
    for (long k = 0; k < CHAIN_SUP_LENGTH(0); k++)
        if (!isfinite(q[k])) return CHAIN_E_NONFINITE;
    double n = q[23];
    if (!(n >= 0.0 && n <= CHAIN_SUP_FACING && n == floor(n))
        || length != CHAIN_SUP_LENGTH((long)n))
        return CHAIN_E_ARGUMENT;
    for (long k = CHAIN_SUP_LENGTH(0); k < length; k++)
        if (!isfinite(q[k])) return CHAIN_E_NONFINITE;
    for (int k = 0; k < SUP_NPARAM + 1; k++)
        if (!(q[k] > 0.0)) return CHAIN_E_ARGUMENT;
    if (!(q[16] >= 0.0)) return CHAIN_E_ARGUMENT;
    s->arm = q[0]; s->jump = q[1]; s->quiet = q[2]; s->freeze = q[3];
    s->force_fraction = q[4]; s->isolation = q[5]; s->overload_fraction = q[6];
    s->retract_m = q[7]; s->retract_s = q[8]; s->clear_s = q[9]; s->return_s = q[10];
    s->stop_s = q[11]; s->before_s = q[12]; s->return_factor = q[13];
    s->baseline_lag = q[14];
    s->rating = q[15];
    s->period = q[16];
    memcpy(s->centre, q + 17, sizeof s->centre);
    s->nfacing = (int)n;
    for (int k = 0; k < s->nfacing; k++) {
        memcpy(s->facing[k], q + 24 + 6 * k, 6 * sizeof(double));
        s->open_side[k] = q[24 + 6 * s->nfacing + k];
    }
    if (s->period > 0.0) { /* the window and its lag, every sample, and some more */
        double cap = ceil((s->period + s->baseline_lag) * rate) + 4.0;
        if (!(cap <= CHAIN_SUP_WINDOW)) return CHAIN_E_ARGUMENT;
        s->cap = (long)cap;
        s->bt = malloc((size_t)s->cap * sizeof(double));
        s->br = malloc((size_t)s->cap * 6 * sizeof(double));
        s->queue = malloc((size_t)s->cap * 6 * sizeof(long));
        if (s->bt == NULL || s->br == NULL || s->queue == NULL) {
            sup_release(s);
            return CHAIN_E_FULL;
        }
    }
    /* the ring holds every sample within before_s, and one more */
    double cap = ceil(s->before_s * rate) + 2.0;
    if (!(cap <= CHAIN_SUP_HISTORY)) return CHAIN_E_ARGUMENT;
    s->hist_cap = (int)cap;
    for (int i = 0; i < 6; i++) {
        s->rezeroed_at[i] = -INFINITY;
        s->frozen_since[i] = NAN;
        s->frozen_ref[i] = NAN;
    }
    s->r_end = NAN;
    s->overload_event = -1;
    s->overload_cleared = NAN;
    return 0;
}

void sup_release(Sup *s) {
    free(s->bt);
    free(s->br);
    free(s->queue);
    s->bt = s->br = NULL;
    s->queue = NULL;
}

/* Each leg's baseline at t (Supervisor._baseline): |r| of t recorded, the window's maximum
 * of each leg (the queues' heads), or the one held through an overload. */
static void baseline(Sup *s, double t, const double *r, int loaded_now, double *base) {
    if (s->period <= 0.0) {
        for (int i = 0; i < 6; i++) base[i] = 0.0;
        return;
    }
    long cap = s->cap, k = s->n % cap;
    s->bt[k] = t;
    memcpy(s->br + 6 * k, r, 6 * sizeof(double));
    s->n++;
    double lagged = t - s->baseline_lag, oldest = t - s->baseline_lag - s->period;
    for (; s->entered < s->n && s->bt[s->entered % cap] <= lagged; s->entered++) {
        const double *v = s->br + 6 * (s->entered % cap);
        for (int i = 0; i < 6; i++) { /* a monotonic queue: the smaller ones before it go */
            long *q = s->queue + cap * i;
            while (s->tail[i] > s->head[i]
                   && s->br[6 * (q[(s->tail[i] - 1) % cap] % cap) + i] <= v[i])
                s->tail[i]--;
            q[s->tail[i] % cap] = s->entered;
            s->tail[i]++;
        }
    }
    for (int i = 0; i < 6; i++) {
        long *q = s->queue + cap * i;
        while (s->tail[i] > s->head[i] && s->bt[q[s->head[i] % cap] % cap] < oldest)
            s->head[i]++;
    }
    if (s->has_held && loaded_now) {
        memcpy(base, s->held, 6 * sizeof(double));
        return;
    }
    s->has_held = 0;
    for (int i = 0; i < 6; i++) {
        const long *q = s->queue + cap * i;
        base[i] = s->tail[i] > s->head[i] ? s->br[6 * (q[s->head[i] % cap] % cap) + i] : 0.0;
    }
}

/* ½(1 − cos πτ) on [0, 1] and its first two derivatives in τ */
static void ramp(double tau, double *a, double *da, double *dda) {
    if (tau <= 0.0) { *a = *da = *dda = 0.0; return; }
    if (tau >= 1.0) { *a = 1.0; *da = *dda = 0.0; return; }
    *a = 0.5 * (1.0 - cos(SUP_PI * tau));
    *da = 0.5 * SUP_PI * sin(SUP_PI * tau);
    *dda = 0.5 * (SUP_PI * SUP_PI) * cos(SUP_PI * tau);
}

void sup_reference(const Sup *s, double t, double *ref) {
    if (!s->retracting) return;
    double a, da, dda;
    ramp((t - s->r_start) / s->r_span, &a, &da, &dda);
    da /= s->r_span;
    dda /= s->r_span * s->r_span;
    if (!isnan(s->r_end)) { /* returning over return_s */
        double b, db, ddb;
        ramp((t - s->r_end) / s->return_s, &b, &db, &ddb);
        db /= s->return_s;
        ddb /= s->return_s * s->return_s;
        double a2 = a * (1 - b), da2 = da * (1 - b) - a * db;
        double dda2 = dda * (1 - b) - 2 * da * db - a * ddb;
        a = a2; da = da2; dda = dda2;
    }
    double target[6];
    memcpy(target, s->has_hold ? s->hold : s->centre, sizeof target);
    target[2] -= s->retract_m;
    for (int i = 0; i < 6; i++) {
        double X = ref[i], Xd = ref[6 + i], Xdd = ref[12 + i], e = target[i] - X;
        ref[i] = X + a * e;
        ref[6 + i] = (1 - a) * Xd + da * e;
        ref[12 + i] = (1 - a) * Xdd - 2 * da * Xd + dda * e;
    }
}

static int detect(Sup *s, double t, int kind, int leg, int action, double value) {
    int k = s->events++;
    s->version++;
    if (k >= CHAIN_SUP_EVENTS) return -1;
    crusher_chain_event *e = &s->record[k];
    e->kind = kind;
    e->leg = leg;
    e->action = action;
    e->detected_at = t;
    e->cleared_at = NAN;
    e->value = value;
    return k;
}

static void begin_stop(Sup *s, double t) {
    if (s->stopping) return;
    s->stopping = 1;
    s->has_hold = 0; /* the stop's pose: the centre, lowered */
    s->retracting = 1;
    s->r_start = t;
    s->r_end = NAN;
    s->r_span = s->stop_s;
}

/* whether the residual is the load's: an overload open or cleared within clear + return */
static int loaded(const Sup *s, double t) {
    if (s->overload) return 1;
    return !isnan(s->overload_cleared) && t - s->overload_cleared < s->clear_s + s->return_s;
}

/* the oldest disturbance estimate kept, as the law's during an overload or an exclusion */
static void keep_before(Sup *s) {
    s->has_before = s->hist_count > 0;
    if (s->has_before) memcpy(s->f_before, s->hist_f[s->hist_head], sizeof s->f_before);
}

void sup_screen(Sup *s, double t, const double *readings, const double *predicted,
                const double *legs, const double *ref_legs, double *out) {
    double r[6], err[6];
    if (t < s->arm) { /* the start-up's transients are the start's */
        memcpy(out, readings, 6 * sizeof(double));
        memcpy(s->last, readings, sizeof s->last);
        s->has_last = 1;
        return;
    }
    { /* the tracking envelope, fading over its period */
        double fade = !s->has_track ? 1.0
                      : exp(-(t - s->t_track) / (s->period > 0.0 ? s->period : 1.0));
        s->has_track = 1;
        s->t_track = t;
        for (int i = 0; i < 6; i++) {
            double e = fabs(legs[i] - ref_legs[i]), kept = s->tracking[i] * fade;
            s->tracking[i] = e > kept || isnan(e) ? e : kept;
        }
    }
    int ok[6], all_ok = 1;
    double emax = 0.0;
    for (int i = 0; i < 6; i++) {
        r[i] = readings[i] - s->rezero[i];
        err[i] = fabs(r[i] - predicted[i]);
        ok[i] = isfinite(r[i]) && !s->excluded[i];
        all_ok &= ok[i];
        if (err[i] > emax || isnan(err[i])) emax = err[i];
    }
    if (s->events == 0 && all_ok && emax > s->innovation_max) s->innovation_max = emax;
    for (int i = 0; i < 6; i++) {
        if (s->excluded[i]) continue;
        double others = 0.0;
        for (int j = 0; j < 6; j++)
            if (j != i && ok[j] && err[j] > others) others = err[j];
        int why = -1; /* CHAIN_ACT_* */
        if (!isfinite(r[i])) {
            why = CHAIN_ACT_MISSING;
        } else if (err[i] > s->jump && others < s->quiet) { /* this leg alone */
            why = CHAIN_ACT_REZERO;
        } else if (!s->stopping && !loaded(s, t) && s->has_last && r[i] == s->last[i]) {
            if (isnan(s->frozen_since[i])) {
                s->frozen_since[i] = t;
                s->frozen_ref[i] = ref_legs[i];
                s->frozen_lag[i] = s->tracking[i];
            } else if (fabs(ref_legs[i] - s->frozen_ref[i]) > s->freeze + 2 * s->frozen_lag[i]) {
                why = CHAIN_ACT_FROZEN;
            }
        } else {
            s->frozen_since[i] = NAN;
        }
        if (why == CHAIN_ACT_REZERO && t - s->rezeroed_at[i] < s->clear_s)
            why = CHAIN_ACT_JUMPING; /* not a miscount: a reading that will not hold */
        if (why == CHAIN_ACT_REZERO) { /* a miscount: the jump off the leg's readings */
            s->rezeroed_at[i] = t;
            double jump = r[i] - predicted[i];
            s->rezero[i] += jump;
            r[i] -= jump;
            detect(s, t, CHAIN_EVENT_ENCODER, i + 1, CHAIN_ACT_REZERO, jump);
        } else if (why >= 0) {
            if (!s->any_excluded) keep_before(s); /* the law keeps the estimate from before */
            s->excluded[i] = 1;
            s->any_excluded = 1;
            detect(s, t, CHAIN_EVENT_ENCODER, i + 1, why, NAN);
            begin_stop(s, t);
        }
    }
    memcpy(s->last, r, sizeof s->last);
    s->has_last = 1;
    for (int i = 0; i < 6; i++) out[i] = s->excluded[i] ? predicted[i] : r[i];
}

void sup_check(Sup *s, double t, const double *residual, const double *wrench) {
    double r[6], base[6];
    for (int i = 0; i < 6; i++) r[i] = fabs(residual[i]);
    baseline(s, t, r, loaded(s, t), base);
    if (t < s->arm) return;
    double rmax = r[0], excess[6];
    int leg = 0;
    for (int i = 0; i < 6; i++) {
        excess[i] = r[i] - base[i];
        if (excess[i] > excess[leg]) leg = i;
        if (r[i] > rmax) rmax = r[i];
    }
    double top = excess[leg], others = -INFINITY;
    for (int i = 0; i < 6; i++)
        if (i != leg && r[i] > others) others = r[i];
    int isolated = r[leg] > s->isolation * others;
    if (s->events == 0 && rmax > s->residual_max) s->residual_max = rmax;
    if (!s->stopping && !loaded(s, t) && top > s->force_fraction * s->rating && isolated) {
        detect(s, t, CHAIN_EVENT_LEG, leg + 1, CHAIN_ACT_STOP, NAN);
        begin_stop(s, t);
        return;
    }
    int over = top > s->overload_fraction * s->rating && (s->overload || !isolated);
    int returning = s->retracting && !isnan(s->r_end) && t - s->r_end < s->return_s;
    if (over && !s->overload && !s->stopping
        && !(returning && top < s->return_factor * s->overload_fraction * s->rating)) {
        memcpy(s->held, base, sizeof s->held); /* the baseline held through it */
        s->has_held = 1;
        double phi = NAN;
        if (s->nfacing > 0) { /* the gyration's pose whose open side faces the load */
            phi = atan2(-wrench[1], -wrench[0]);
            int best = 0;
            double off_best = INFINITY;
            for (int k = 0; k < s->nfacing; k++) {
                double d = s->open_side[k] - phi, off = fabs(atan2(sin(d), cos(d)));
                if (off < off_best) { off_best = off; best = k; }
            }
            memcpy(s->hold, s->facing[best], sizeof s->hold);
            s->has_hold = 1;
        }
        s->overload = 1;
        s->overload_event = detect(s, t, CHAIN_EVENT_OVERLOAD, 0, CHAIN_ACT_OPEN, phi);
        s->overload_cleared = NAN;
        keep_before(s);
        if (!s->retracting || !isnan(s->r_end)) {
            s->retracting = 1;
            s->r_start = t;
            s->r_end = NAN;
            s->r_span = s->retract_s;
        }
    }
    if (s->overload) {
        if (over) {
            s->quiet_on = 0;
        } else if (!s->quiet_on) {
            s->quiet_on = 1;
            s->quiet_since = t;
        } else if (t - s->quiet_since >= s->clear_s && t - s->r_start >= s->retract_s) {
            if (s->overload_event >= 0) s->record[s->overload_event].cleared_at = t;
            s->version++;
            s->overload = 0;
            s->overload_cleared = t;
            if (!s->stopping) s->r_end = t; /* a stop since holds its own pose */
        }
    }
}

void sup_disturbance(Sup *s, double t, const double *f, double *out) {
    int k;
    if (s->hist_count == s->hist_cap) { /* full: the oldest goes (it is older than before_s) */
        s->hist_head = (s->hist_head + 1) % s->hist_cap;
        s->hist_count--;
    }
    k = (s->hist_head + s->hist_count) % s->hist_cap;
    s->hist_t[k] = t;
    memcpy(s->hist_f[k], f, sizeof s->hist_f[k]);
    s->hist_count++;
    while (s->hist_count > 0 && s->hist_t[s->hist_head] < t - s->before_s) {
        s->hist_head = (s->hist_head + 1) % s->hist_cap;
        s->hist_count--;
    }
    int frozen = s->overload || s->any_excluded;
    memcpy(out, frozen && s->has_before ? s->f_before : f, 6 * sizeof(double));
}
