/* Hashes the material bed's load and pressures (their bits) over a set of states, so that
 * tests/test_compiled_bed_bits.py can compare builds: argv[1] is the bed vector (doubles, as
 * crusher_pin/_ext/bed.h), argv[2] the states (X[6], Xd[6] per row, doubles). */
#include <stdio.h>
#include <stdlib.h>

#include "bed.h"

static double *read_all(const char *path, long *count) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long bytes = ftell(f);
    fseek(f, 0, SEEK_SET);
    double *buf = malloc(bytes);
    *count = (long)fread(buf, sizeof(double), bytes / sizeof(double), f);
    fclose(f);
    return buf;
}

int main(int argc, char **argv) {
    long nb, ns;
    if (argc != 3) return 2;
    double *bed = read_all(argv[1], &nb), *st = read_all(argv[2], &ns);
    if (!bed || !st) return 2;
    long n = (long)bed[0];
    double Q[6], *pr = malloc(n * sizeof(double));
    unsigned long long h = 1469598103934665603ULL; /* FNV-1a over the bytes */
    for (long k = 0; k + 12 <= ns; k += 12) {
        bed_load(bed, st + k, st + k + 6, Q, pr);
        const unsigned char *p = (const unsigned char *)Q;
        for (int i = 0; i < 48; i++) { h ^= p[i]; h *= 1099511628211ULL; }
        p = (const unsigned char *)pr;
        for (long i = 0; i < 8 * n; i++) { h ^= p[i]; h *= 1099511628211ULL; }
    }
    printf("%016llx\n", h);
    free(bed); free(st); free(pr);
    return 0;
}
