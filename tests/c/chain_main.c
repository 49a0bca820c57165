/* A real-time loop's use of the compiled controller step, without Python: read a controller's
 * settings and a run's readings from a text file, step through them, print each command.
 * Then the misuse a loop must survive: unknown and freed handles, NaN, a reading beyond the
 * stroke; each must return its status, never crash.
 *
 *   cc -O2 -I crusher_pin/_ext chain_main.c crusher_pin/_ext/{chain,lagrange,laws,stage,bed,closure,supervise,css}.c -lm
 *   ./a.out settings.txt > commands.txt
 *
 * The file: one array per line, "name count v1 v2 ...", names as crusher_chain_config's. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "crusher_chain.h"

#define MAXV 400000

typedef struct { char name[32]; long n; double *v; } Array;
static Array arrays[40];
static int narrays;

static const Array *get(const char *name) {
    for (int k = 0; k < narrays; k++)
        if (strcmp(arrays[k].name, name) == 0) return &arrays[k];
    fprintf(stderr, "missing %s\n", name);
    exit(2);
}

int main(int argc, char **argv) {
    if (argc != 2) return 2;
    FILE *fh = fopen(argv[1], "r");
    if (!fh) return 2;
    while (narrays < 40) {
        Array *a = &arrays[narrays];
        if (fscanf(fh, "%31s %ld", a->name, &a->n) != 2) break;
        if (a->n < 0 || a->n > MAXV) return 2;
        a->v = malloc((a->n ? a->n : 1) * sizeof(double));
        for (long i = 0; i < a->n; i++)
            if (fscanf(fh, "%lf", &a->v[i]) != 1) return 2;
        narrays++;
    }
    fclose(fh);
    const double *s = get("scalars")->v; /* rate, law, smin, smax, pose_input, delay, ramp,
                                             lead, hold */
    const Array *bed = get("bed");
    crusher_chain_config cfg = {
        .rate = s[0], .law = (int)s[1], .law_vector = get("law_vector")->v,
        .law_length = (int)get("law_vector")->n, .model = get("model")->v,
        .stroke_min = s[2], .stroke_max = s[3], .trajectory = get("trajectory")->v,
        .offsets = get("offsets")->v, .pose_input = (int)s[4], .delay = (int)s[5],
        .states = (int)get("Gamma")->n, .Phi = get("Phi")->v, .Gamma = get("Gamma")->v,
        .L = get("L")->v, .fvec = get("fvec")->v, .bed = bed->n ? bed->v : NULL,
        .bed_length = bed->n, .bed_ramp = s[6], .lead = s[7], .X0 = get("X0")->v,
        .Xd0 = get("Xd0")->v, .hold = (int)s[8]};
    int h = crusher_chain_new(&cfg);
    if (h <= 0) {
        printf("new %d %s\n", h, crusher_chain_message(h));
        return 1;
    }
    const Array *t = get("times"), *r = get("readings");
    double cmd[6];
    for (long k = 0; k < t->n; k++) {
        int it = crusher_chain_step(h, t->v[k], r->v + 6 * k, cmd);
        if (it < 0) {
            printf("step %ld %d %s\n", k, it, crusher_chain_message(it));
            return 1;
        }
        printf("%d %.17g %.17g %.17g %.17g %.17g %.17g\n", it, cmd[0], cmd[1], cmd[2], cmd[3],
               cmd[4], cmd[5]);
    }
    /* misuse: each must return its status */
    double nan6[6], far6[6], X[6];
    for (int i = 0; i < 6; i++) {
        nan6[i] = i == 2 ? NAN : r->v[i];
        far6[i] = r->v[i] + (i == 0 ? 1.0 : 0.0);
    }
    printf("misuse nan %d\n", crusher_chain_step(h, 1.0, nan6, cmd));
    printf("misuse time %d\n", crusher_chain_step(h, NAN, r->v, cmd));
    printf("misuse stroke %d\n", crusher_chain_step(h, 1.0, far6, cmd));
    printf("misuse null %d\n", crusher_chain_step(h, 1.0, NULL, cmd));
    printf("misuse never %d\n", crusher_chain_step(h + 7, 1.0, r->v, cmd));
    printf("misuse zero %d\n", crusher_chain_step(0, 1.0, r->v, cmd));
    printf("misuse free %d\n", crusher_chain_free(h));
    printf("misuse freed %d\n", crusher_chain_step(h, 1.0, r->v, cmd));
    printf("misuse freed_state %d\n", crusher_chain_state(h, X, NULL, NULL, NULL));
    printf("misuse free_again %d\n", crusher_chain_free(h));
    printf("misuse new_null %d\n", crusher_chain_new(NULL));
    return 0;
}
