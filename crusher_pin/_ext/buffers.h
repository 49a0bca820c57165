/* Float64 arguments at the Python boundary of the compiled twins.
 *
 * Every array argument must be a C-contiguous buffer of float64 ("d"): float32, integers,
 * complex, bytes or objects are refused with a TypeError naming the argument, never read or
 * written as doubles. Sizes are checked by the callers (need / need_len). */
#ifndef CRUSHER_BUFFERS_H
#define CRUSHER_BUFFERS_H

#include <Python.h>
#include <string.h>

static inline int crusher_is_f64(const Py_buffer *b) {
    const char *f = b->format;
    if (b->itemsize != 8 || f == NULL) return 0;
    if (f[0] == '@' || f[0] == '=' || f[0] == '<') f++;
    return strcmp(f, "d") == 0;
}

/* o's float64 buffer into b (writable when asked); 0 with an exception otherwise */
static inline int get_f64(PyObject *o, Py_buffer *b, int writable, const char *what) {
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(o, b, flags) < 0) {
        PyErr_Clear();
        PyErr_Format(PyExc_TypeError, "%s: expected a %sC-contiguous float64 array, got %.100s",
                     what, writable ? "writable " : "", Py_TYPE(o)->tp_name);
        memset(b, 0, sizeof *b);
        return 0;
    }
    if (!crusher_is_f64(b)) {
        PyErr_Format(PyExc_TypeError, "%s: expected float64 values, got format '%s'", what,
                     b->format ? b->format : "B");
        PyBuffer_Release(b);
        memset(b, 0, sizeof *b);
        return 0;
    }
    return 1;
}

/* PyArg_ParseTuple "O&" converters: a read-only / writable float64 buffer */
static inline int f64_convert(PyObject *o, void *p, int writable) {
    Py_buffer *b = p;
    if (o == NULL) { /* cleanup after a later argument failed */
        if (b->obj) PyBuffer_Release(b);
        return 1;
    }
    return get_f64(o, b, writable, writable ? "output array" : "array") ? Py_CLEANUP_SUPPORTED
                                                                       : 0;
}
static inline int f64_in(PyObject *o, void *p) { return f64_convert(o, p, 0); }
static inline int f64_out(PyObject *o, void *p) { return f64_convert(o, p, 1); }

#endif
