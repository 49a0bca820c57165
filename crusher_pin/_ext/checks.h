/* Value checks of the compiled twins' inputs (module.c), shared with engine.c. */
#ifndef CRUSHER_CHECKS_H
#define CRUSHER_CHECKS_H

#include <Python.h>

/* 1 when law (n doubles) is a valid computed-torque or robust law vector; else 0 with a
 * ValueError naming what is wrong */
int law_ok(const double *l, Py_ssize_t n);

/* 1 when bed (len doubles) is a packed bed of a sane size (bed.h); else 0 with a ValueError */
int bed_ok(const double *b, Py_ssize_t len);

#endif
