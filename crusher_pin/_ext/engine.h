/* Whole steps of the closed loop, compiled (crusher_pin._compiled.Engine): the adaptive
 * IMEX step of crusher_pin.sim.integrators.DenseOutput on crusher_pin.sim.closed_loop.ClosedLoop,
 * the plant's constrained dynamics called through Pinocchio's Python binding. */
#ifndef CRUSHER_ENGINE_H
#define CRUSHER_ENGINE_H

#include <Python.h>

/* Add the Engine type to module m; 0, or -1 with an exception set. */
int engine_register(PyObject *m);

#endif
