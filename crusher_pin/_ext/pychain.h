/* Registers the compiled controller step's Python functions (pychain.c). */
#ifndef CRUSHER_PYCHAIN_H
#define CRUSHER_PYCHAIN_H

#include <Python.h>

int chain_register(PyObject *m);

#endif
