/*
 * Compiled kernels of the CLIK step: each replaces several small numpy operations.
 *
 * A control step works on arrays of 3 to a few tens of numbers, where the cost of a numpy
 * call (about 0.4 us) dwarfs its arithmetic. Each kernel here is one call that does what
 * several numpy calls would, on float64 arrays of any strides, with no allocation. The
 * numpy reference of every kernel is clikqp/kernels/reference.py: it defines what the
 * kernel computes, and the tests compare the two.
 *
 * Every argument is checked before any element is touched, and a mismatch raises an
 * exception naming the argument: TypeError for a wrong type or dtype (or a read-only output),
 * ValueError for a wrong shape, a misaligned array, an output overlapping another argument's
 * memory, or an integer out of range, OverflowError for an integer (or real) too large for a C
 * integer (double). Sizes come from the arrays' own buffers and index arithmetic is bounded
 * before it is done, so no argument makes a kernel read or write outside its arrays, whatever
 * its strides (negative, zero, transposed). reference.py raises the same exception types for
 * the same inputs.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

/* A float64 array seen through the buffer protocol: element (i, j) at p[i * rs + j * cs]. */
typedef struct {
    Py_buffer view;
    double *p;
    Py_ssize_t rows, cols, rs, cs; /* strides in elements; a vector has cols == 1 */
} Array;

static int is_float64(const char *format) {
    if (format == NULL) return 1; /* PyBUF_FORMAT not honoured: unsigned bytes; checked by size */
    if (format[0] == '<' || format[0] == '=' || format[0] == '@') format++;
    return format[0] == 'd' && format[1] == '\0';
}

/* numpy's rule: an empty array is aligned; else the address and the strides of the axes longer
 * than 1 are multiples of 8 (the strides of length-1 axes are never used). */
static int is_aligned(const Py_buffer *v) {
    uintptr_t bits = (uintptr_t)v->buf;
    for (int k = 0; k < v->ndim; k++) {
        if (v->shape[k] == 0) return 1;
        if (v->shape[k] > 1) bits |= (uintptr_t)v->strides[k];
    }
    return (bits % 8) == 0;
}

#define VEC (-1) /* the cols of a vector argument: shape (rows,) */

/* Acquire `object` as a float64 array of shape (rows, cols) (cols == VEC: a vector of rows). */
/* A numpy array of native float64 read through numpy's own fields: what its buffer export
 * would give (the same data, shape and strides; nothing to release), without building the
 * buffer's format string on every call. 0 if it is not such an array (the caller then takes
 * the buffer protocol, with its errors). */
static int numpy_view(PyObject *object, Py_buffer *v, int writable) {
    if (!PyArray_CheckExact(object)) return 0;
    PyArrayObject *array = (PyArrayObject *)object;
    if (PyArray_TYPE(array) != NPY_DOUBLE || !PyArray_ISNOTSWAPPED(array) ||
        (writable && !PyArray_ISWRITEABLE(array)) || sizeof(npy_intp) != sizeof(Py_ssize_t))
        return 0;
    memset(v, 0, sizeof *v);
    v->buf = PyArray_DATA(array);
    v->obj = NULL; /* PyBuffer_Release does nothing: the caller holds the argument */
    v->len = PyArray_NBYTES(array);
    v->itemsize = 8;
    v->readonly = !PyArray_ISWRITEABLE(array);
    v->ndim = PyArray_NDIM(array);
    v->format = "d";
    v->shape = (Py_ssize_t *)PyArray_DIMS(array);
    v->strides = (Py_ssize_t *)PyArray_STRIDES(array);
    return 1;
}

static int get_array(PyObject *object, Array *a, Py_ssize_t rows, Py_ssize_t cols,
                     int writable, const char *name) {
    int flags = PyBUF_STRIDES | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (!numpy_view(object, &a->view, writable) &&
        PyObject_GetBuffer(object, &a->view, flags) < 0) {
        PyErr_Clear();
        PyErr_Format(PyExc_TypeError, "%s must be a %sfloat64 array, got %.80s", name,
                     writable ? "writable " : "", Py_TYPE(object)->tp_name);
        return -1;
    }
    Py_buffer *v = &a->view;
    int ndim = cols == VEC ? 1 : 2;
    if (v->itemsize != 8 || !is_float64(v->format)) {
        PyErr_Format(PyExc_TypeError, "%s must have dtype float64", name);
        goto fail;
    }
    if (v->ndim != ndim || v->shape[0] != rows || (cols != VEC && v->shape[1] != cols)) {
        if (cols != VEC)
            PyErr_Format(PyExc_ValueError, "%s must have shape (%zd, %zd)", name, rows, cols);
        else
            PyErr_Format(PyExc_ValueError, "%s must have shape (%zd,)", name, rows);
        goto fail;
    }
    if (!is_aligned(v)) {
        PyErr_Format(PyExc_ValueError, "%s must be aligned to float64 elements", name);
        goto fail;
    }
    a->p = (double *)v->buf;
    a->rows = rows;
    a->cols = cols == VEC ? 1 : cols;
    a->rs = v->strides[0] / 8;
    a->cs = cols == VEC ? 0 : v->strides[1] / 8;
    return 0;
fail:
    PyBuffer_Release(v);
    return -1;
}

/* The length of a vector argument, or -1 with TypeError set. */
static Py_ssize_t vector_length(PyObject *object, const char *name) {
    Py_buffer view;
    if (!numpy_view(object, &view, 0) &&
        PyObject_GetBuffer(object, &view, PyBUF_STRIDES | PyBUF_FORMAT) < 0) {
        PyErr_Clear();
        PyErr_Format(PyExc_TypeError, "%s must be a float64 array, got %.80s", name,
                     Py_TYPE(object)->tp_name);
        return -1;
    }
    Py_ssize_t n = view.ndim >= 1 ? view.shape[0] : -1;
    int ok = view.ndim == 1;
    PyBuffer_Release(&view);
    if (!ok) {
        PyErr_Format(PyExc_ValueError, "%s must be one-dimensional", name);
        return -1;
    }
    return n;
}

static void release(Array *arrays, int count) {
    for (int i = 0; i < count; i++) PyBuffer_Release(&arrays[i].view);
}

/* What one array argument must be: a vector of `rows` (cols == VEC) or a (rows, cols) matrix. */
typedef struct {
    const char *name;
    Py_ssize_t rows, cols;
    int writable; /* 1: an output that must not overlap any other argument; 2: an output the
                     kernel writes only after reading every input, which may alias them */
} Spec;

/* The byte range [*low, *high) an array's elements occupy; empty for a zero-size array. */
static void extent(const Py_buffer *v, uintptr_t *low, uintptr_t *high) {
    uintptr_t lo = (uintptr_t)v->buf, hi = lo + (uintptr_t)v->itemsize;
    for (int k = 0; k < v->ndim; k++) {
        if (v->shape[k] == 0) {
            *low = *high = lo;
            return;
        }
        /* (shape - 1) * |stride| spans memory the exporter owns: it cannot overflow. */
        uintptr_t span = (uintptr_t)(v->shape[k] - 1) *
                         (uintptr_t)(v->strides[k] < 0 ? -v->strides[k] : v->strides[k]);
        if (v->strides[k] < 0)
            lo -= span;
        else
            hi += span;
    }
    *low = lo;
    *high = hi;
}

static int overlap(const Py_buffer *a, const Py_buffer *b) {
    uintptr_t alo, ahi, blo, bhi;
    extent(a, &alo, &ahi);
    extent(b, &blo, &bhi);
    return alo < ahi && blo < bhi && alo < bhi && blo < ahi;
}

/* Acquire args[0 .. count - 1] as described by specs; on failure release what was taken. */
static int get_arrays(PyObject *const *args, Array *a, const Spec *specs, int count) {
    for (int k = 0; k < count; k++) {
        if (get_array(args[k], &a[k], specs[k].rows, specs[k].cols, specs[k].writable,
                      specs[k].name) < 0) {
            release(a, k);
            return -1;
        }
    }
    for (int k = 0; k < count; k++) {
        if (specs[k].writable != 1) continue;
        for (int j = 0; j < count; j++) {
            if (j != k && overlap(&a[k].view, &a[j].view)) {
                PyErr_Format(PyExc_ValueError, "%s must not overlap %s in memory", specs[k].name,
                             specs[j].name);
                release(a, count);
                return -1;
            }
        }
    }
    return 0;
}

#define AT(a, i, j) ((a).p[(i) * (a).rs + (j) * (a).cs])
#define EL(a, i) ((a).p[(i) * (a).rs])

static int check_nargs(Py_ssize_t nargs, Py_ssize_t expected, const char *function) {
    if (nargs != expected) {
        PyErr_Format(PyExc_TypeError, "%s() takes %zd arguments (%zd given)", function, expected,
                     nargs);
        return -1;
    }
    return 0;
}

static int get_double(PyObject *object, double *value, const char *name) {
    *value = PyFloat_AsDouble(object);
    if (*value == -1.0 && PyErr_Occurred()) {
        if (PyErr_ExceptionMatches(PyExc_OverflowError)) {
            PyErr_Clear();
            PyErr_Format(PyExc_OverflowError, "%s is too large for a float64", name);
        } else {
            PyErr_Clear();
            PyErr_Format(PyExc_TypeError, "%s must be a real number", name);
        }
        return -1;
    }
    return 0;
}

/* An integer argument (an int or any object with __index__) as a Py_ssize_t: TypeError if it
 * is not an integer, OverflowError if it does not fit. */
static int get_index(PyObject *object, Py_ssize_t *value, const char *name) {
    PyObject *index = PyNumber_Index(object);
    if (index == NULL) {
        PyErr_Clear();
        PyErr_Format(PyExc_TypeError, "%s must be an integer", name);
        return -1;
    }
    *value = PyLong_AsSsize_t(index);
    Py_DECREF(index);
    if (*value == -1 && PyErr_Occurred()) {
        PyErr_Clear();
        PyErr_Format(PyExc_OverflowError, "%s does not fit in a C ssize_t", name);
        return -1;
    }
    return 0;
}

/* log of a rotation matrix R (3 x 3, any strides) into w (3): angle in [0, pi]. */
static void so3_log(const double r[9], double w[3]) {
    double c = 0.5 * (r[0] + r[4] + r[8] - 1.0);
    double a0 = r[7] - r[5], a1 = r[2] - r[6], a2 = r[3] - r[1]; /* 2 sin(theta) u */
    double s = 0.5 * sqrt(a0 * a0 + a1 * a1 + a2 * a2);
    if (c > 1.0) c = 1.0;
    if (c < -1.0) c = -1.0;
    double theta = atan2(s, c);
    if (c > -0.99) {
        /* theta / (2 sin theta), by its series where sin theta / theta loses digits */
        double t2 = theta * theta;
        double f = theta < 1e-4 ? 0.5 * (1.0 + t2 / 6.0 + 7.0 * t2 * t2 / 360.0)
                                : 0.5 * theta / s;
        w[0] = f * a0;
        w[1] = f * a1;
        w[2] = f * a2;
        return;
    }
    /* Near pi the antisymmetric part vanishes: the axis comes from the symmetric part,
     * (R + R^T) / 2 - c I = (1 - c) u u^T, its sign from the antisymmetric part. */
    double d = 1.0 - c, u[3];
    int i = 0;
    if (r[4] > r[0]) i = 1;
    if (r[8] > r[4 * i]) i = 2;
    double ui = (r[4 * i] - c) / d;
    ui = sqrt(ui > 0.0 ? ui : 0.0);
    for (int j = 0; j < 3; j++)
        u[j] = j == i ? ui : 0.5 * (r[3 * i + j] + r[3 * j + i]) / (d * ui);
    if (u[0] * a0 + u[1] * a1 + u[2] * a2 < 0.0) {
        u[0] = -u[0];
        u[1] = -u[1];
        u[2] = -u[2];
    }
    w[0] = theta * u[0];
    w[1] = theta * u[1];
    w[2] = theta * u[2];
}

static void read3x3(const Array *a, double r[9]) {
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) r[3 * i + j] = AT(*a, i, j);
}

PyDoc_STRVAR(log3_doc,
"log3(out, rotation) -> None\n\n"
"Write the rotation vector (3,) rad of rotation (3, 3), angle in [0, pi], into out.");

static PyObject *k_log3(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[2];
    const Spec specs[2] = {{"out", 3, VEC, 2}, {"rotation", 3, 3, 0}};
    double r[9], w[3];
    if (check_nargs(nargs, 2, "log3") < 0 || get_arrays(args, a, specs, 2) < 0) return NULL;
    read3x3(&a[1], r);
    so3_log(r, w);
    for (int i = 0; i < 3; i++) EL(a[0], i) = w[i];
    release(a, 2);
    Py_RETURN_NONE;
}

PyDoc_STRVAR(pose_velocity_doc,
"pose_velocity(out, position, rotation, target_position, target_rotation, target_twist,\n"
"              position_gain, orientation_gain) -> None\n\n"
"Write the CLIK task velocity (6,) into out: target_twist + [Kp (p_d - p); Ko log(R_d R^T)],\n"
"position (3,) m, rotations (3, 3), target_twist (6,) [m/s; rad/s], gains 1/s.");

static PyObject *k_pose_velocity(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[6];
    const Spec specs[6] = {{"out", 6, VEC, 2}, {"position", 3, VEC, 0}, {"rotation", 3, 3, 0},
                           {"target_position", 3, VEC, 0}, {"target_rotation", 3, 3, 0},
                           {"target_twist", 6, VEC, 0}};
    double kp, ko, rot[9], target[9], rel[9], w[3], out[6];
    if (check_nargs(nargs, 8, "pose_velocity") < 0 ||
        get_double(args[6], &kp, "position_gain") < 0 ||
        get_double(args[7], &ko, "orientation_gain") < 0 || get_arrays(args, a, specs, 6) < 0)
        return NULL;
    read3x3(&a[2], rot);
    read3x3(&a[4], target);
    for (int i = 0; i < 3; i++) /* R_d R^T */
        for (int j = 0; j < 3; j++)
            rel[3 * i + j] = target[3 * i] * rot[3 * j] + target[3 * i + 1] * rot[3 * j + 1] +
                             target[3 * i + 2] * rot[3 * j + 2];
    so3_log(rel, w);
    for (int i = 0; i < 3; i++) {
        out[i] = EL(a[5], i) + kp * (EL(a[3], i) - EL(a[1], i));
        out[3 + i] = EL(a[5], 3 + i) + ko * w[i];
    }
    for (int i = 0; i < 6; i++) EL(a[0], i) = out[i]; /* out may alias an input: write last */
    release(a, 6);
    Py_RETURN_NONE;
}

/* 0 if the m rows k = start + i step (i < m) index a 3-vector, else -1 with ValueError set. */
static int check_axes(Py_ssize_t start, Py_ssize_t step, Py_ssize_t m) {
    /* Bounded one by one before the product, which then cannot overflow. */
    if (m < 1 || m > 3 || start < 0 || start > 2 || step < 1 || step > 2 ||
        start + (m - 1) * step > 2) {
        PyErr_Format(PyExc_ValueError,
                     "axes start=%zd, step=%zd for %zd rows do not index a 3-vector", start, step,
                     m);
        return -1;
    }
    return 0;
}

PyDoc_STRVAR(axis_velocity_doc,
"axis_velocity(out, target_velocity, target, actual, gains, start, step) -> None\n\n"
"Write the CLIK velocity of m axes into out (m,): for axis k = start + i step of the (3,)\n"
"vectors, out[i] = target_velocity[k] + gains[i] (target[k] - actual[k]); gains (m,) 1/s.");

static PyObject *k_axis_velocity(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[5];
    Py_ssize_t start, step;
    if (check_nargs(nargs, 7, "axis_velocity") < 0 || get_index(args[5], &start, "start") < 0 ||
        get_index(args[6], &step, "step") < 0)
        return NULL;
    Py_ssize_t m = vector_length(args[0], "out");
    if (m < 0) return NULL;
    if (check_axes(start, step, m) < 0) return NULL;
    const Spec specs[5] = {{"out", m, VEC, 2}, {"target_velocity", 3, VEC, 0}, {"target", 3, VEC, 0},
                           {"actual", 3, VEC, 0}, {"gains", m, VEC, 0}};
    if (get_arrays(args, a, specs, 5) < 0) return NULL;
    double out[3];
    for (Py_ssize_t i = 0; i < m; i++) {
        Py_ssize_t k = start + i * step;
        out[i] = EL(a[1], k) + EL(a[4], i) * (EL(a[2], k) - EL(a[3], k));
    }
    for (Py_ssize_t i = 0; i < m; i++) EL(a[0], i) = out[i]; /* out may alias an input */
    release(a, 5);
    Py_RETURN_NONE;
}

PyDoc_STRVAR(normal_equations_doc,
"normal_equations(hessian, linear, jacobian, velocity, weight, accumulate) -> None\n\n"
"Least-squares cost w/2 ||J x - v||^2 into a QP: hessian (n, n) = [hessian +] w J^T J\n"
"(overwritten unless accumulate), linear (n,) -= w J^T v; J (m, n), v (m,).");

static PyObject *k_normal_equations(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[4];
    double weight;
    if (check_nargs(nargs, 6, "normal_equations") < 0 ||
        get_double(args[4], &weight, "weight") < 0)
        return NULL;
    int accumulate = PyObject_IsTrue(args[5]);
    if (accumulate < 0) return NULL;
    Py_ssize_t n = vector_length(args[1], "linear");
    if (n < 0) return NULL;
    Py_ssize_t m = vector_length(args[3], "velocity");
    if (m < 0) return NULL;
    const Spec specs[4] = {{"hessian", n, n, 1}, {"linear", n, VEC, 1}, {"jacobian", m, n, 0},
                           {"velocity", m, VEC, 0}};
    if (get_arrays(args, a, specs, 4) < 0) return NULL;
    Array H = a[0], c = a[1], J = a[2], v = a[3];
    for (Py_ssize_t i = 0; i < n; i++) {
        double g = 0.0;
        for (Py_ssize_t k = 0; k < m; k++) g += AT(J, k, i) * EL(v, k);
        EL(c, i) -= weight * g;
        for (Py_ssize_t j = i; j < n; j++) {
            double s = 0.0;
            for (Py_ssize_t k = 0; k < m; k++) s += AT(J, k, i) * AT(J, k, j);
            s *= weight;
            if (accumulate) {
                AT(H, i, j) += s;
                if (j != i) AT(H, j, i) += s;
            } else {
                AT(H, i, j) = s;
                AT(H, j, i) = s;
            }
        }
    }
    release(a, 4);
    Py_RETURN_NONE;
}

PyDoc_STRVAR(affine_doc,
"affine(out, slope, x, offset) -> None\n\n"
"Write slope * x - offset into out, all (n,).");

static PyObject *k_affine(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[4];
    if (check_nargs(nargs, 4, "affine") < 0) return NULL;
    Py_ssize_t n = vector_length(args[0], "out");
    if (n < 0) return NULL;
    const Spec specs[4] = {{"out", n, VEC, 1}, {"slope", n, VEC, 0}, {"x", n, VEC, 0},
                           {"offset", n, VEC, 0}};
    if (get_arrays(args, a, specs, 4) < 0) return NULL;
    for (Py_ssize_t i = 0; i < n; i++) EL(a[0], i) = EL(a[1], i) * EL(a[2], i) - EL(a[3], i);
    release(a, 4);
    Py_RETURN_NONE;
}

PyDoc_STRVAR(position_bounds_doc,
"position_bounds(bounds, limits, q, scale) -> None\n\n"
"Write scale * (limits - q) into bounds, both (2, n) [rows: lower, upper]; q (n,).");

static PyObject *k_position_bounds(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[3];
    double scale;
    if (check_nargs(nargs, 4, "position_bounds") < 0 || get_double(args[3], &scale, "scale") < 0)
        return NULL;
    Py_ssize_t n = vector_length(args[2], "q");
    if (n < 0) return NULL;
    const Spec specs[3] = {{"bounds", 2, n, 1}, {"limits", 2, n, 0}, {"q", n, VEC, 0}};
    if (get_arrays(args, a, specs, 3) < 0) return NULL;
    for (Py_ssize_t j = 0; j < n; j++) {
        double qj = EL(a[2], j);
        AT(a[0], 0, j) = scale * (AT(a[1], 0, j) - qj);
        AT(a[0], 1, j) = scale * (AT(a[1], 1, j) - qj);
    }
    release(a, 3);
    Py_RETURN_NONE;
}

PyDoc_STRVAR(clamp_bounds_doc,
"clamp_bounds(bounds, limits) -> None\n\n"
"Tighten bounds (2, n) to limits (2, n): row 0 to at least limits[0], row 1 to at most\n"
"limits[1]. A NaN bound stays NaN.");

static PyObject *k_clamp_bounds(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[2];
    Py_buffer probe;
    if (check_nargs(nargs, 2, "clamp_bounds") < 0) return NULL;
    if (PyObject_GetBuffer(args[0], &probe, PyBUF_STRIDES) < 0) {
        PyErr_Clear();
        PyErr_SetString(PyExc_TypeError, "bounds must be a float64 array of shape (2, n)");
        return NULL;
    }
    Py_ssize_t n = probe.ndim == 2 ? probe.shape[1] : -1;
    PyBuffer_Release(&probe);
    if (n < 0) {
        PyErr_SetString(PyExc_ValueError, "bounds must have shape (2, n)");
        return NULL;
    }
    const Spec specs[2] = {{"bounds", 2, n, 1}, {"limits", 2, n, 0}};
    if (get_arrays(args, a, specs, 2) < 0) return NULL;
    for (Py_ssize_t j = 0; j < n; j++) {
        /* fmax/fmin would drop a NaN bound; a NaN must reach the solver's input check */
        double lo = AT(a[1], 0, j), hi = AT(a[1], 1, j);
        if (AT(a[0], 0, j) < lo) AT(a[0], 0, j) = lo;
        if (AT(a[0], 1, j) > hi) AT(a[0], 1, j) = hi;
    }
    release(a, 2);
    Py_RETURN_NONE;
}

static int all_finite(const Array *x) {
    int finite = 1;
    for (Py_ssize_t i = 0; i < x->rows; i++) finite &= isfinite(EL(*x, i)) != 0;
    return finite;
}

PyDoc_STRVAR(clip_finite_doc,
"clip_finite(x, lower, upper) -> bool\n\n"
"Clip x (n,) into [lower, upper] in place and return True; return False, x untouched,\n"
"if x has a NaN or infinite entry.");

static PyObject *k_clip_finite(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[3];
    if (check_nargs(nargs, 3, "clip_finite") < 0) return NULL;
    Py_ssize_t n = vector_length(args[0], "x");
    if (n < 0) return NULL;
    const Spec specs[3] = {{"x", n, VEC, 1}, {"lower", n, VEC, 0}, {"upper", n, VEC, 0}};
    if (get_arrays(args, a, specs, 3) < 0) return NULL;
    int finite = all_finite(&a[0]);
    if (finite) {
        for (Py_ssize_t i = 0; i < n; i++) {
            double x = EL(a[0], i), lo = EL(a[1], i), hi = EL(a[2], i);
            EL(a[0], i) = x < lo ? lo : (x > hi ? hi : x);
        }
    }
    release(a, 3);
    return PyBool_FromLong(finite);
}

PyDoc_STRVAR(euler_step_doc,
"euler_step(q, qdot, dt) -> bool\n\n"
"Advance q (n,) rad by qdot (n,) rad/s over dt s in place and return True; return False,\n"
"q untouched, if qdot has a NaN or infinite entry.");

static PyObject *k_euler_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[2];
    double dt;
    if (check_nargs(nargs, 3, "euler_step") < 0 || get_double(args[2], &dt, "dt") < 0)
        return NULL;
    Py_ssize_t n = vector_length(args[0], "q");
    if (n < 0) return NULL;
    const Spec specs[2] = {{"q", n, VEC, 1}, {"qdot", n, VEC, 0}};
    if (get_arrays(args, a, specs, 2) < 0) return NULL;
    int finite = all_finite(&a[1]);
    if (finite)
        for (Py_ssize_t i = 0; i < n; i++) EL(a[0], i) += EL(a[1], i) * dt;
    release(a, 2);
    return PyBool_FromLong(finite);
}

PyDoc_STRVAR(dh_kinematics_doc,
"dh_kinematics(position, rotation, jacobian, q, table, tool) -> None\n\n"
"Write the tool frame's position (3,) m, rotation (3, 3) and geometric Jacobian (6, n)\n"
"(linear rows at the tool point, then angular; world frame) of a serial arm whose joint i\n"
"follows row i of table (n, 5) = [alpha_{i-1}, a_{i-1}, d_i, theta_offset_i, prismatic_i]\n"
"(modified DH: RotX(alpha) TransX(a) RotZ(theta) TransZ(d)), at q (n,), tool offset (3,).");

static PyObject *k_dh_kinematics(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[6];
    if (check_nargs(nargs, 6, "dh_kinematics") < 0) return NULL;
    Py_ssize_t n = vector_length(args[3], "q");
    if (n < 0) return NULL;
    const Spec specs[6] = {{"position", 3, VEC, 1}, {"rotation", 3, 3, 1}, {"jacobian", 6, n, 1},
                           {"q", n, VEC, 0},        {"table", n, 5, 0},    {"tool", 3, VEC, 0}};
    if (get_arrays(args, a, specs, 6) < 0) return NULL;
    Array J = a[2], table = a[4];
    double R[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, p[3] = {0, 0, 0}, L[9], t[3], next[9];
    /* First pass: joint frames; the Jacobian holds the axis z_i (rows 3-5) and the frame
     * origin o_i, a point on that axis (rows 0-2), until the tool point is known. */
    for (Py_ssize_t i = 0; i < n; i++) {
        double alpha = AT(table, i, 0), length = AT(table, i, 1), d = AT(table, i, 2);
        double theta = AT(table, i, 3), qi = EL(a[3], i);
        if (AT(table, i, 4) != 0.0)
            d += qi;
        else
            theta += qi;
        double c = cos(theta), s = sin(theta), ca = cos(alpha), sa = sin(alpha);
        L[0] = c, L[1] = -s, L[2] = 0.0;
        L[3] = s * ca, L[4] = c * ca, L[5] = -sa;
        L[6] = s * sa, L[7] = c * sa, L[8] = ca;
        t[0] = length, t[1] = -sa * d, t[2] = ca * d;
        for (int r = 0; r < 3; r++) {
            p[r] += R[3 * r] * t[0] + R[3 * r + 1] * t[1] + R[3 * r + 2] * t[2];
            for (int k = 0; k < 3; k++)
                next[3 * r + k] =
                    R[3 * r] * L[k] + R[3 * r + 1] * L[3 + k] + R[3 * r + 2] * L[6 + k];
        }
        memcpy(R, next, sizeof R);
        for (int r = 0; r < 3; r++) {
            AT(J, r, i) = p[r];
            AT(J, 3 + r, i) = R[3 * r + 2];
        }
    }
    double tip[3];
    for (int r = 0; r < 3; r++)
        tip[r] = p[r] + R[3 * r] * EL(a[5], 0) + R[3 * r + 1] * EL(a[5], 1) +
                 R[3 * r + 2] * EL(a[5], 2);
    for (Py_ssize_t i = 0; i < n; i++) {
        double z0 = AT(J, 3, i), z1 = AT(J, 4, i), z2 = AT(J, 5, i);
        if (AT(table, i, 4) != 0.0) { /* prismatic: moves the tip along z_i, no rotation */
            AT(J, 0, i) = z0, AT(J, 1, i) = z1, AT(J, 2, i) = z2;
            AT(J, 3, i) = AT(J, 4, i) = AT(J, 5, i) = 0.0;
        } else { /* revolute: z_i x (tip - o_i) */
            double l0 = tip[0] - AT(J, 0, i), l1 = tip[1] - AT(J, 1, i), l2 = tip[2] - AT(J, 2, i);
            AT(J, 0, i) = z1 * l2 - z2 * l1;
            AT(J, 1, i) = z2 * l0 - z0 * l2;
            AT(J, 2, i) = z0 * l1 - z1 * l0;
        }
    }
    for (int r = 0; r < 3; r++) {
        EL(a[0], r) = tip[r];
        for (int k = 0; k < 3; k++) AT(a[1], r, k) = R[3 * r + k];
    }
    release(a, 6);
    Py_RETURN_NONE;
}

/* Cholesky factor of the k x k SPD matrix in m (row-major, overwritten by L); 0 if not SPD. */
static int cholesky(double *m, Py_ssize_t k) {
    for (Py_ssize_t j = 0; j < k; j++) {
        double d = m[j * k + j];
        for (Py_ssize_t p = 0; p < j; p++) d -= m[j * k + p] * m[j * k + p];
        if (!(d > 0.0)) return 0;
        d = sqrt(d);
        m[j * k + j] = d;
        for (Py_ssize_t i = j + 1; i < k; i++) {
            double v = m[i * k + j];
            for (Py_ssize_t p = 0; p < j; p++) v -= m[i * k + p] * m[j * k + p];
            m[i * k + j] = v / d;
        }
    }
    return 1;
}

/* Solve L L' z = r in place (r overwritten by z), L the factor cholesky left in m. */
static void cholesky_solve(const double *m, double *r, Py_ssize_t k) {
    for (Py_ssize_t a = 0; a < k; a++) { /* L y = r, then L' z = y */
        double v = r[a];
        for (Py_ssize_t c = 0; c < a; c++) v -= m[a * k + c] * r[c];
        r[a] = v / m[a * k + a];
    }
    for (Py_ssize_t a = k - 1; a >= 0; a--) {
        double v = r[a];
        for (Py_ssize_t c = a + 1; c < k; c++) v -= m[c * k + a] * r[c];
        r[a] = v / m[a * k + a];
    }
}

/* Solve the k x k system m z = r in place by Gaussian elimination with partial pivoting
 * (m and r overwritten, z in r); 0 if a pivot vanishes. */
static int lu_solve(double *m, double *r, Py_ssize_t k) {
    for (Py_ssize_t j = 0; j < k; j++) {
        Py_ssize_t pivot = j;
        for (Py_ssize_t i = j + 1; i < k; i++)
            if (fabs(m[i * k + j]) > fabs(m[pivot * k + j])) pivot = i;
        if (!(fabs(m[pivot * k + j]) > 0.0)) return 0;
        if (pivot != j) {
            for (Py_ssize_t c = 0; c < k; c++) {
                double t = m[j * k + c];
                m[j * k + c] = m[pivot * k + c];
                m[pivot * k + c] = t;
            }
            double t = r[j];
            r[j] = r[pivot];
            r[pivot] = t;
        }
        for (Py_ssize_t i = j + 1; i < k; i++) {
            double f = m[i * k + j] / m[j * k + j];
            if (f == 0.0) continue;
            for (Py_ssize_t c = j; c < k; c++) m[i * k + c] -= f * m[j * k + c];
            r[i] -= f * r[j];
        }
    }
    for (Py_ssize_t i = k - 1; i >= 0; i--) {
        double v = r[i];
        for (Py_ssize_t c = i + 1; c < k; c++) v -= m[i * k + c] * r[c];
        r[i] = v / m[i * k + i];
    }
    return 1;
}

/* A dense QP, min 1/2 x'Px + q'x s.t. G x <= h, A x = b, lo <= x <= hi, and the scratch memory
 * of its polishing rounds. The working set fixes some variables at a bound (side) and holds
 * some rows of G as equalities (in_set, listed in rows). */
typedef struct {
    const Array *P, *q, *G, *h, *A, *b, *lo, *hi;
    Py_ssize_t n, mi, me;
    double *xw, *m, *r, *sol; /* n; size^2; size; size, size = n + me + mi */
    int *side;                /* -1 at the lower bound, +1 at the upper one, 0 free */
    int *in_set;              /* 1 for a row of G in the working set */
    Py_ssize_t *free_idx, *rows;
    Py_ssize_t k, mw; /* free variables, working rows of G */
} PolishQP;

/* Entry (a, c) of the working set's KKT matrix [P_FF A_F' G_WF'; A_F 0 0; G_WF 0 0]. */
static double kkt_entry(const PolishQP *w, Py_ssize_t a, Py_ssize_t c) {
    Py_ssize_t k = w->k, me = w->me;
    if (a >= k && c >= k) return 0.0;
    if (a >= k) { /* a constraint row, c a free variable */
        Py_ssize_t j = w->free_idx[c];
        return a < k + me ? AT(*w->A, a - k, j) : AT(*w->G, w->rows[a - k - me], j);
    }
    Py_ssize_t i = w->free_idx[a];
    if (c < k) return AT(*w->P, i, w->free_idx[c]);
    return c < k + me ? AT(*w->A, c - k, i) : AT(*w->G, w->rows[c - k - me], i);
}

/* The row a >= k of the constraint block: its right-hand side with the fixed part moved. */
static double constraint_rhs(const PolishQP *w, Py_ssize_t a) {
    Py_ssize_t k = w->k, me = w->me, n = w->n;
    const Array *M = a < k + me ? w->A : w->G;
    Py_ssize_t row = a < k + me ? a - k : w->rows[a - k - me];
    double v = a < k + me ? EL(*w->b, row) : EL(*w->h, row);
    for (Py_ssize_t j = 0; j < n; j++)
        if (w->side[j]) v -= AT(*M, row, j) * w->xw[j];
    return v;
}

/* Solve the working set's equality-constrained QP for the free variables (into xw) and the
 * rows' multipliers (sol[k ..]): by Cholesky of P_FF without rows, else by LU of the KKT
 * matrix. Returns 0 if the system is singular in all but name. */
static int solve_working_set(PolishQP *w) {
    Py_ssize_t n = w->n, k = w->k, size = k + w->me + w->mw;
    double *m = w->m, *r = w->r, *sol = w->sol, scale = 0.0;
    for (Py_ssize_t a = 0; a < size; a++) { /* right-hand side */
        double v;
        if (a < k) {
            Py_ssize_t i = w->free_idx[a];
            v = -EL(*w->q, i);
            for (Py_ssize_t j = 0; j < n; j++)
                if (w->side[j]) v -= AT(*w->P, i, j) * w->xw[j];
        } else {
            v = constraint_rhs(w, a);
        }
        r[a] = sol[a] = v;
        if (fabs(v) > scale) scale = fabs(v);
    }
    for (Py_ssize_t a = 0; a < size; a++)
        for (Py_ssize_t c = 0; c < size; c++) m[a * size + c] = kkt_entry(w, a, c);
    if (size == k) {
        if (!cholesky(m, k)) return 0;
        cholesky_solve(m, sol, k);
    } else if (!lu_solve(m, sol, size)) {
        return 0;
    }
    double residual = 0.0; /* of the whole system, as in the general rounds */
    for (Py_ssize_t a = 0; a < size; a++) {
        double v = -r[a];
        for (Py_ssize_t c = 0; c < size; c++) v += kkt_entry(w, a, c) * sol[c];
        if (fabs(v) > residual) residual = fabs(v);
    }
    if (!(residual <= 1e-9 * (1.0 + scale))) return 0;
    for (Py_ssize_t a = 0; a < k; a++) w->xw[w->free_idx[a]] = sol[a];
    return 1;
}

/* The active-set rounds of polish_qp. Returns 1 with the certified point in xw, 0 if they
 * cannot certify one. */
static int polish_rounds(PolishQP *w, const Array *x, double guess_tol, double feas_tol,
                         double dual_tol) {
    Py_ssize_t n = w->n, mi = w->mi, me = w->me, constraints = mi;
    const Array *lo = w->lo, *hi = w->hi;
    int *side = w->side;
    double *xw = w->xw;
    for (Py_ssize_t i = 0; i < n; i++) {
        double xi = EL(*x, i), l = EL(*lo, i), h = EL(*hi, i);
        constraints += isfinite(l) + isfinite(h);
        side[i] = 0;
        if (isfinite(l) && xi - l <= guess_tol * (1.0 + fabs(l)))
            side[i] = -1;
        else if (isfinite(h) && h - xi <= guess_tol * (1.0 + fabs(h)))
            side[i] = 1;
    }
    for (Py_ssize_t j = 0; j < mi; j++) {
        double g = 0.0, hj = EL(*w->h, j);
        for (Py_ssize_t i = 0; i < n; i++) g += AT(*w->G, j, i) * EL(*x, i);
        w->in_set[j] = hj - g <= guess_tol * (1.0 + fabs(hj));
    }
    for (Py_ssize_t round = 0; round < 2 * (constraints + 1); round++) {
        Py_ssize_t k = 0, mw = 0;
        for (Py_ssize_t i = 0; i < n; i++) {
            if (side[i])
                xw[i] = side[i] < 0 ? EL(*lo, i) : EL(*hi, i);
            else
                w->free_idx[k++] = i;
        }
        for (Py_ssize_t j = 0; j < mi; j++)
            if (w->in_set[j]) w->rows[mw++] = j;
        w->k = k, w->mw = mw;
        if (k + me + mw && !solve_working_set(w)) return 0;
        /* The most violated bound of a free variable or row outside the working set joins. */
        Py_ssize_t worst = -1;
        int worst_side = 0;
        double worst_violation = 0.0;
        for (Py_ssize_t a = 0; a < k; a++) {
            Py_ssize_t i = w->free_idx[a];
            double xi = xw[i], l = EL(*lo, i), h = EL(*hi, i);
            double above = xi - h - feas_tol * (1.0 + fabs(h));
            double below = l - xi - feas_tol * (1.0 + fabs(l));
            if (isfinite(h) && above > worst_violation)
                worst = i, worst_side = 1, worst_violation = above;
            if (isfinite(l) && below > worst_violation)
                worst = i, worst_side = -1, worst_violation = below;
        }
        for (Py_ssize_t j = 0; j < mi; j++) {
            if (w->in_set[j]) continue;
            double g = -EL(*w->h, j);
            for (Py_ssize_t i = 0; i < n; i++) g += AT(*w->G, j, i) * xw[i];
            double violation = g - feas_tol * (1.0 + fabs(EL(*w->h, j)));
            if (violation > worst_violation) worst = n + j, worst_side = 0, worst_violation = violation;
        }
        if (worst >= n) {
            w->in_set[worst - n] = 1;
            continue;
        }
        if (worst >= 0) {
            side[worst] = worst_side;
            continue;
        }
        /* Multipliers: +-(P x + q + A' y + G_W' z)_i of the fixed bounds, z of the rows. */
        Py_ssize_t weakest = -1;
        double lowest = INFINITY, largest = 0.0;
        for (Py_ssize_t i = 0; i < n; i++) {
            if (!side[i]) continue;
            double v = EL(*w->q, i);
            for (Py_ssize_t j = 0; j < n; j++) v += AT(*w->P, i, j) * xw[j];
            for (Py_ssize_t e = 0; e < me; e++) v += AT(*w->A, e, i) * w->sol[k + e];
            for (Py_ssize_t c = 0; c < mw; c++) v += AT(*w->G, w->rows[c], i) * w->sol[k + me + c];
            double multiplier = side[i] < 0 ? v : -v;
            if (fabs(multiplier) > largest) largest = fabs(multiplier);
            if (multiplier < lowest) lowest = multiplier, weakest = i;
        }
        for (Py_ssize_t c = 0; c < mw; c++) {
            double multiplier = w->sol[k + me + c];
            if (fabs(multiplier) > largest) largest = fabs(multiplier);
            if (multiplier < lowest) lowest = multiplier, weakest = n + w->rows[c];
        }
        if (weakest >= 0 && lowest < -dual_tol * (1.0 + largest)) {
            if (weakest >= n)
                w->in_set[weakest - n] = 0;
            else
                side[weakest] = 0;
            continue;
        }
        return 1;
    }
    return 0;
}

PyDoc_STRVAR(polish_qp_doc,
"polish_qp(out, x, P, q, G, h, A, b, lower, upper, guess_tol, feas_tol, dual_tol) -> bool\n\n"
"Polish an approximate minimiser x (n,) of 1/2 x'Px + q'x s.t. G x <= h (G (mi, n)), A x = b\n"
"(A (me, n)), lower <= x <= upper (+-inf for no bound; P (n, n) SPD; mi, me >= 0) to the exact\n"
"optimum of its active set, certified by the KKT conditions: bounds and rows within guess_tol\n"
"(relative to 1 + |bound|) of x start the working set; each round solves the free variables\n"
"exactly (Cholesky of P's free block, or LU of the KKT matrix with rows), then adds the most\n"
"violated bound or row or drops the most negative multiplier. Return True with the optimum in\n"
"out (n,), or False (out unspecified) when the system is singular or not positive definite,\n"
"or no round certifies.");

static PyObject *k_polish_qp(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[10];
    double guess_tol, feas_tol, dual_tol;
    if (check_nargs(nargs, 13, "polish_qp") < 0 ||
        get_double(args[10], &guess_tol, "guess_tol") < 0 ||
        get_double(args[11], &feas_tol, "feas_tol") < 0 ||
        get_double(args[12], &dual_tol, "dual_tol") < 0)
        return NULL;
    Py_ssize_t n = vector_length(args[1], "x");
    if (n < 0) return NULL;
    Py_ssize_t mi = vector_length(args[5], "h");
    if (mi < 0) return NULL;
    Py_ssize_t me = vector_length(args[7], "b");
    if (me < 0) return NULL;
    const Spec specs[10] = {{"out", n, VEC, 2},    {"x", n, VEC, 0},  {"P", n, n, 0},
                            {"q", n, VEC, 0},      {"G", mi, n, 0},   {"h", mi, VEC, 0},
                            {"A", me, n, 0},       {"b", me, VEC, 0}, {"lower", n, VEC, 0},
                            {"upper", n, VEC, 0}};
    if (get_arrays(args, a, specs, 10) < 0) return NULL;
    /* The scratch holds n + size^2 + 2 size + 1 doubles, size = n + mi + me; refuse sizes whose
     * count would overflow (h and b may be zero-stride views of any length when n == 0). */
    Py_ssize_t limit = PY_SSIZE_T_MAX / (Py_ssize_t)sizeof(double) / 4;
    Py_ssize_t size = 0;
    if (n > limit || mi > limit - n || me > limit - n - mi ||
        ((size = n + mi + me) > 0 && size > (limit - 1) / size)) {
        release(a, 10);
        PyErr_Format(PyExc_OverflowError, "polish_qp: n + mi + me = %zd + %zd + %zd is too large",
                     n, mi, me);
        return NULL;
    }
    double *work = PyMem_Malloc((size_t)(n + size * size + 2 * size + 1) * sizeof(double));
    int *flags = PyMem_Malloc((size_t)(n + mi + 1) * sizeof(int));
    Py_ssize_t *indices = PyMem_Malloc((size_t)(n + mi + 1) * sizeof(Py_ssize_t));
    if (work == NULL || flags == NULL || indices == NULL) {
        PyMem_Free(work);
        PyMem_Free(flags);
        PyMem_Free(indices);
        release(a, 10);
        return PyErr_NoMemory();
    }
    PolishQP w = {&a[2], &a[3], &a[4], &a[5], &a[6], &a[7], &a[8], &a[9], n, mi, me,
                  work, work + n, work + n + size * size, work + n + size * size + size,
                  flags, flags + n, indices, indices + n, 0, 0};
    int certified = polish_rounds(&w, &a[1], guess_tol, feas_tol, dual_tol);
    if (certified)
        for (Py_ssize_t i = 0; i < n; i++) EL(a[0], i) = w.xw[i];
    PyMem_Free(work);
    PyMem_Free(flags);
    PyMem_Free(indices);
    release(a, 10);
    return PyBool_FromLong(certified);
}

/* Acquire one QP data argument if it is an aligned float64 array of shape (rows, cols) (a
 * vector: cols == VEC), C-contiguous if asked; 0 (no exception set) if it is anything else. */
static int qp_argument(PyObject *object, Py_buffer *v, Py_ssize_t rows, Py_ssize_t cols,
                       int contiguous) {
    if (PyObject_GetBuffer(object, v, PyBUF_STRIDES | PyBUF_FORMAT) < 0) {
        PyErr_Clear();
        return 0;
    }
    int ok = v->itemsize == 8 && is_float64(v->format) && v->ndim == (cols == VEC ? 1 : 2) &&
             v->shape[0] == rows && (cols == VEC || v->shape[1] == cols) && is_aligned(v) &&
             (!contiguous || PyBuffer_IsContiguous(v, 'C'));
    if (!ok) PyBuffer_Release(v);
    return ok;
}

/* 1 if every element of the (rows, cols) array (cols == VEC: a vector) is finite. */
static int finite_matrix(const Py_buffer *v, Py_ssize_t rows, Py_ssize_t cols) {
    const char *base = (const char *)v->buf;
    Py_ssize_t rs = v->strides[0], cs = cols == VEC ? 0 : v->strides[1];
    int finite = 1;
    for (Py_ssize_t i = 0; i < rows; i++)
        for (Py_ssize_t j = 0; j < (cols == VEC ? 1 : cols); j++)
            finite &= isfinite(*(const double *)(base + i * rs + j * cs)) != 0;
    return finite;
}

PyDoc_STRVAR(qp_check_doc,
"qp_check(layout, P, q, G, h, A, b, lower, upper) -> bool\n\n"
"Return True if the data of min 1/2 x'Px + q'x s.t. G x <= h, A x = b, lower <= x <= upper\n"
"has the layout (n, m_in, m_eq, has_lower, has_upper) (ints; G, h are None iff m_in == 0, A, b\n"
"iff m_eq == 0, a bound iff its flag is 0) and is usable as it is: aligned float64 arrays, P\n"
"(n, n), q, h, b and the bounds C-contiguous, G (m_in, n) and A (m_eq, n) of any strides, P, q,\n"
"G, h, A, b finite, the bounds without NaN, lower < +inf, upper > -inf and lower <= upper.\n"
"False otherwise (never an exception for the data): the caller's full check then says why.\n"
"A layout that is not a tuple of 5 ints raises TypeError, negative sizes or flags other than\n"
"0 and 1 ValueError, an int beyond ssize_t OverflowError.");

static PyObject *k_qp_check(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    static const char *const names[5] = {"n", "m_in", "m_eq", "has_lower", "has_upper"};
    Py_ssize_t dims[5];
    if (check_nargs(nargs, 9, "qp_check") < 0) return NULL;
    if (!PyTuple_Check(args[0]) || PyTuple_GET_SIZE(args[0]) != 5) {
        PyErr_SetString(PyExc_TypeError, "layout must be a tuple of 5 integers");
        return NULL;
    }
    for (int k = 0; k < 5; k++) {
        if (get_index(PyTuple_GET_ITEM(args[0], k), &dims[k], names[k]) < 0) return NULL;
        if (dims[k] < 0 || (k >= 3 && dims[k] > 1)) {
            PyErr_Format(PyExc_ValueError, "layout %s must be %s, got %zd", names[k],
                         k >= 3 ? "0 or 1" : ">= 0", dims[k]);
            return NULL;
        }
    }
    Py_ssize_t n = dims[0], m_in = dims[1], m_eq = dims[2];
    /* shape, contiguity and presence of P, q, G, h, A, b, lower, upper */
    const Py_ssize_t shape[8][2] = {{n, n}, {n, VEC}, {m_in, n}, {m_in, VEC},
                                    {m_eq, n}, {m_eq, VEC}, {n, VEC}, {n, VEC}};
    const int contiguous[8] = {1, 1, 0, 1, 0, 1, 1, 1};
    const int present[8] = {1, 1, m_in > 0, m_in > 0, m_eq > 0, m_eq > 0, dims[3] == 1,
                            dims[4] == 1};
    Py_buffer views[8];
    int taken = 0, ok = 1;
    for (int k = 0; k < 8 && ok; k++) {
        if ((args[1 + k] != Py_None) != present[k]) {
            ok = 0;
        } else if (present[k]) {
            ok = qp_argument(args[1 + k], &views[taken], shape[k][0], shape[k][1], contiguous[k]);
            if (ok) taken++;
        } else {
            continue;
        }
        if (ok && k < 6) ok = finite_matrix(&views[taken - 1], shape[k][0], shape[k][1]);
    }
    if (ok && (dims[3] || dims[4])) {
        const double *lo = dims[3] ? (const double *)views[taken - 1 - dims[4]].buf : NULL;
        const double *hi = dims[4] ? (const double *)views[taken - 1].buf : NULL;
        for (Py_ssize_t i = 0; i < n; i++) {
            double l = lo ? lo[i] : -INFINITY, u = hi ? hi[i] : INFINITY;
            /* false for NaN: every comparison with NaN is */
            ok &= l <= u && l < INFINITY && u > -INFINITY;
        }
    }
    for (int k = 0; k < taken; k++) PyBuffer_Release(&views[k]);
    return PyBool_FromLong(ok);
}

/* The smallest Cholesky pivot of the m x m matrix, relative to the largest, below which the
 * low-rank minimiser is refused: a nearly singular matrix (rows that the free joints cannot
 * span, met only through a tiny diagonal) would lose up to cond * eps in x by cancellation. */
#define LOW_RANK_PIVOT_RATIO 1e-5

PyDoc_STRVAR(low_rank_minimiser_doc,
"low_rank_minimiser(x, e, u, jacobian, inverse_weights, v, lower, upper) -> int\n\n"
"Write x = u + (J E^-1)^T (diag(inverse_weights) + J E^-1 J^T)^-1 (v - J u) (n,) for\n"
"E = diag(e) (n,), J (m, n), v (m,): the minimiser of 1/2 ||x - u||_E^2 + 1/2 ||J x - v||_W^2\n"
"with W^-1 = diag(inverse_weights). Return 1 if x is finite and within [lower, upper] (n,),\n"
"0 if it is finite and outside, -1 if the m x m matrix is not finite and positive definite,\n"
"or nearly singular (a Cholesky pivot L_ii^2 below 1e-5 times the largest; x untouched),\n"
"or x is not finite.");

static PyObject *k_low_rank_minimiser(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[8];
    if (check_nargs(nargs, 8, "low_rank_minimiser") < 0) return NULL;
    Py_ssize_t n = vector_length(args[0], "x");
    if (n < 0) return NULL;
    Py_ssize_t m = vector_length(args[5], "v");
    if (m < 0) return NULL;
    const Spec specs[8] = {{"x", n, VEC, 1},          {"e", n, VEC, 0},
                           {"u", n, VEC, 0},          {"jacobian", m, n, 0},
                           {"inverse_weights", m, VEC, 0}, {"v", m, VEC, 0},
                           {"lower", n, VEC, 0},      {"upper", n, VEC, 0}};
    if (get_arrays(args, a, specs, 8) < 0) return NULL;
    if (m > 4096) { /* bounds m * m below any overflow; the tasks' rows are a few tens */
        release(a, 8);
        PyErr_SetString(PyExc_ValueError, "v must have at most 4096 rows");
        return NULL;
    }
    Array x = a[0], e = a[1], u = a[2], J = a[3], iw = a[4], v = a[5];
    /* One block: gram (m, m), y (m,), the rows of J E^-1 (m, n) and a contiguous copy of J
     * (m, n), so that the m^2 n / 2 products of the Gram matrix run on contiguous rows with
     * no division (the reference's scaled = J / e, then scaled J^T). */
    double *gram = PyMem_Malloc(sizeof(double) * (size_t)(m * m + m + 2 * m * n + 1));
    if (gram == NULL) {
        release(a, 8);
        return PyErr_NoMemory();
    }
    double *y = gram + m * m;
    double *scaled = y + m;
    double *rows = scaled + m * n;
    int status = 1;
    for (Py_ssize_t r = 0; r < m; r++) {
        double s = EL(v, r);
        for (Py_ssize_t i = 0; i < n; i++) {
            double jr = AT(J, r, i);
            rows[r * n + i] = jr;
            scaled[r * n + i] = jr / EL(e, i);
            s -= jr * EL(u, i);
        }
        y[r] = s;
    }
    /* gram = (J E^-1) J^T + diag(iw) (lower triangle), y = v - J u */
    for (Py_ssize_t r = 0; r < m; r++) {
        const double *sr = scaled + r * n;
        for (Py_ssize_t c = 0; c <= r; c++) {
            const double *jc = rows + c * n;
            /* four partial sums: independent chains of additions (the products are the
             * reference's; only the order of the sum differs, by rounding) */
            double g0 = 0.0, g1 = 0.0, g2 = 0.0, g3 = 0.0;
            Py_ssize_t i = 0;
            for (; i + 4 <= n; i += 4) {
                g0 += sr[i] * jc[i];
                g1 += sr[i + 1] * jc[i + 1];
                g2 += sr[i + 2] * jc[i + 2];
                g3 += sr[i + 3] * jc[i + 3];
            }
            for (; i < n; i++) g0 += sr[i] * jc[i];
            double g = (g0 + g1) + (g2 + g3);
            if (c == r) g += EL(iw, r);
            if (!isfinite(g)) status = -1;
            gram[r * m + c] = g;
        }
    }
    if (status == 1 && !cholesky(gram, m)) status = -1;
    if (status == 1 && m > 0) { /* the pivots L_ii^2: their spread bounds cond from below */
        double low = gram[0], high = gram[0];
        for (Py_ssize_t r = 1; r < m; r++) {
            double p = gram[r * m + r];
            low = p < low ? p : low;
            high = p > high ? p : high;
        }
        if (low * low < LOW_RANK_PIVOT_RATIO * high * high) status = -1;
    }
    if (status == 1) {
        cholesky_solve(gram, y, m); /* L z = y, then L^T y = z */
        for (Py_ssize_t i = 0; i < n; i++) {
            double s = 0.0;
            for (Py_ssize_t r = 0; r < m; r++) s += scaled[r * n + i] * y[r];
            double xi = EL(u, i) + s;
            EL(x, i) = xi;
            if (!isfinite(xi)) status = -1;
            else if (status == 1 && !(xi >= EL(a[6], i) && xi <= EL(a[7], i))) status = 0;
        }
    }
    PyMem_Free(gram);
    release(a, 8);
    return PyLong_FromLong(status);
}

/* numpy's minimum and maximum: a NaN operand gives NaN (fmin/fmax would drop it). */
static double nan_min(double a, double b) { return (a < b || a != a) ? a : b; }
static double nan_max(double a, double b) { return (a > b || a != a) ? a : b; }

/* The rows of viable_bounds' table (clikqp.limits.viability builds it once per dt). */
enum {
    VIABLE_UPPER_DT2, VIABLE_LOWER_DT2, VIABLE_OPEN_UPPER, VIABLE_OPEN_LOWER, VIABLE_TWO_OVER_A,
    VIABLE_HALF_A, VIABLE_NEXT_COUNT, VIABLE_VMAX_DT, VIABLE_A, VIABLE_TABLE_ROWS
};
/* A box emptier than this, relative to A + |v| / dt + 1 rad/s^2, is rounding (not reported). */
#define VIABLE_GAP_TOLERANCE 1e-9

/* The upper bound on a (rad/s^2) of one side from its position constraints: the one-step
 * position 2 (d - w) and the discrete stop's h(m) at the two step counts around m*, raised to
 * +inf where that side has no limit (open = +inf; -inf where it has one). d = distance to the
 * limit / dt^2, w = speed toward it / dt. The operations are those of the numpy reference. */
static double viable_side(double d, double w, double two_over_a, double half_a,
                          double next_count, double open) {
    double position = d - w;
    position = position + position;
    double c = d - w * 0.5;
    double low = nan_max(floor(sqrt(nan_max(c, 0.0) * two_over_a)), 1.0);
    double high = low + next_count, base = w + half_a;
    position = nan_min(position, c / low + half_a * low - base);
    position = nan_min(position, c / high + half_a * high - base);
    return nan_max(position, open);
}

PyDoc_STRVAR(viable_bounds_doc,
"viable_bounds(out, empty, q, qdot, table, dt) -> int\n\n"
"Write the viable acceleration box [a_min; a_max] (2, n) rad/s^2 of joints at q (n,) rad and\n"
"qdot (n,) rad/s for a step of dt s (> 0, finite) into out, with table (9, n) the constants\n"
"of that dt (rows: upper / dt^2, -lower / dt^2 (0 where infinite), -inf or +inf where that\n"
"limit is finite or not, 2 / A, A / 2 (0 where A is inf), 1 where A is finite else 0,\n"
"vmax / dt, A). A joint whose box is empty gets one braking value in both rows; empty (n,)\n"
"gets 1.0 where that gap exceeds 1e-9 (A + |qdot| / dt + 1), 0.0 elsewhere. Return the\n"
"number of 1.0 entries. See clikqp.limits.viability for the formulas.");

static PyObject *k_viable_bounds(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[5];
    double dt;
    if (check_nargs(nargs, 6, "viable_bounds") < 0 || get_double(args[5], &dt, "dt") < 0)
        return NULL;
    if (!(dt > 0.0 && dt < INFINITY)) { /* false for NaN too */
        PyErr_SetString(PyExc_ValueError, "dt must be a positive finite number");
        return NULL;
    }
    Py_ssize_t n = vector_length(args[2], "q");
    if (n < 0) return NULL;
    const Spec specs[5] = {{"out", 2, n, 1}, {"empty", n, VEC, 1}, {"q", n, VEC, 0},
                           {"qdot", n, VEC, 0}, {"table", VIABLE_TABLE_ROWS, n, 0}};
    if (get_arrays(args, a, specs, 5) < 0) return NULL;
    Array out = a[0], empty = a[1], q = a[2], qdot = a[3], T = a[4];
    double inv_dt2 = 1.0 / (dt * dt), inv_dt = 1.0 / dt;
    long reported = 0;
    for (Py_ssize_t j = 0; j < n; j++) {
        double v = EL(qdot, j), p = inv_dt2 * EL(q, j), w = inv_dt * v;
        double two_over_a = AT(T, VIABLE_TWO_OVER_A, j), half_a = AT(T, VIABLE_HALF_A, j);
        double next_count = AT(T, VIABLE_NEXT_COUNT, j), vmax_dt = AT(T, VIABLE_VMAX_DT, j);
        double A = AT(T, VIABLE_A, j);
        /* The lower side is the upper one of -q: d = -lower / dt^2 + q / dt^2, w -> -w. */
        double up = viable_side(AT(T, VIABLE_UPPER_DT2, j) - p, w, two_over_a, half_a,
                                next_count, AT(T, VIABLE_OPEN_UPPER, j));
        double down = viable_side(AT(T, VIABLE_LOWER_DT2, j) + p, -w, two_over_a, half_a,
                                  next_count, AT(T, VIABLE_OPEN_LOWER, j));
        double hi = nan_min(vmax_dt - w, A), lo_neg = nan_min(vmax_dt + w, A);
        double top = nan_min(up, hi), bottom = nan_min(down, lo_neg);
        double gap = -(top + bottom), flag = 0.0;
        AT(out, 0, j) = -bottom;
        AT(out, 1, j) = top;
        if (gap > 0.0) { /* empty box: brake toward the side with less room, or the speed */
            double lo = -lo_neg, a_max = up, a_min = -down;
            double value = a_max - lo < hi - a_min ? nan_min(nan_max(a_max, lo), hi)
                                                   : nan_min(nan_max(a_min, lo), hi);
            if (lo > hi) value = v > 0.0 ? -A : A;
            AT(out, 0, j) = value;
            AT(out, 1, j) = value;
            double scale = fabs(v) / dt + 1.0 + (isfinite(A) ? A : 0.0);
            if (gap > VIABLE_GAP_TOLERANCE * scale) flag = 1.0;
        }
        EL(empty, j) = flag;
        reported += flag != 0.0;
    }
    release(a, 5);
    return PyLong_FromLong(reported);
}

/* Row k of J (any strides) times x: the sum in column order. */
static double row_dot(const Array *J, Py_ssize_t k, const Array *x) {
    double s = 0.0;
    for (Py_ssize_t j = 0; j < J->cols; j++) s += AT(*J, k, j) * EL(*x, j);
    return s;
}

/* The second-order CLIK acceleration of one task row, in the numpy reference's operation
 * order: (K_D (v_ff - J qdot) + K_P e + a_ff) - Jdot qdot. */
static double row_acceleration(double velocity, double jqdot, double kd, double error,
                               double kp, double feedforward, double drift) {
    double a = (velocity - jqdot) * kd;
    a += error * kp;
    a += feedforward;
    return a - drift;
}

PyDoc_STRVAR(position_acceleration_doc,
"position_acceleration(out, frame_jacobian, qdot, position, target, target_velocity,\n"
"                      target_acceleration, drift, kp, kd, start, step) -> None\n\n"
"Write the CLIK acceleration of m position axes into out (m,) m/s^2: for axis k = start +\n"
"i step, out[i] = a_ff[k] + kd[i] (v_ff[k] - (J qdot)[k]) + kp[i] (target[k] - position[k])\n"
"- drift[k], with J the linear rows of frame_jacobian (6, n), qdot (n,) rad/s, position,\n"
"target (3,) m, target_velocity (3,) m/s, target_acceleration (3,) m/s^2, drift (6,) the\n"
"frame's Jdot qdot [m/s^2; rad/s^2], gains kp (m,) 1/s^2 and kd (m,) 1/s.");

static PyObject *k_position_acceleration(PyObject *self, PyObject *const *args,
                                         Py_ssize_t nargs) {
    Array a[10];
    Py_ssize_t start, step;
    if (check_nargs(nargs, 12, "position_acceleration") < 0 ||
        get_index(args[10], &start, "start") < 0 || get_index(args[11], &step, "step") < 0)
        return NULL;
    Py_ssize_t m = vector_length(args[0], "out");
    if (m < 0) return NULL;
    Py_ssize_t n = vector_length(args[2], "qdot");
    if (n < 0) return NULL;
    if (check_axes(start, step, m) < 0) return NULL;
    const Spec specs[10] = {
        {"out", m, VEC, 1},         {"frame_jacobian", 6, n, 0},      {"qdot", n, VEC, 0},
        {"position", 3, VEC, 0},    {"target", 3, VEC, 0},            {"target_velocity", 3, VEC, 0},
        {"target_acceleration", 3, VEC, 0}, {"drift", 6, VEC, 0},     {"kp", m, VEC, 0},
        {"kd", m, VEC, 0}};
    if (get_arrays(args, a, specs, 10) < 0) return NULL;
    for (Py_ssize_t i = 0; i < m; i++) {
        Py_ssize_t k = start + i * step;
        EL(a[0], i) = row_acceleration(EL(a[5], k), row_dot(&a[1], k, &a[2]), EL(a[9], i),
                                       EL(a[4], k) - EL(a[3], k), EL(a[8], i), EL(a[6], k),
                                       EL(a[7], k));
    }
    release(a, 10);
    Py_RETURN_NONE;
}

PyDoc_STRVAR(pose_acceleration_doc,
"pose_acceleration(out, frame_jacobian, qdot, position, rotation, target_position,\n"
"                  target_rotation, target_twist, target_acceleration, drift, kp, kd) -> None\n\n"
"Write the CLIK acceleration of a pose into out (6,) [m/s^2; rad/s^2]: a_ff + kd (v_ff - J qdot)\n"
"+ kp e - drift, rowwise, with J = frame_jacobian (6, n), qdot (n,) rad/s, the error e =\n"
"[target_position - position; log(target_rotation rotation^T)] (positions (3,) m, rotations\n"
"(3, 3)), target_twist (6,) [m/s; rad/s], target_acceleration and drift (Jdot qdot) (6,)\n"
"[m/s^2; rad/s^2], gains kp (6,) 1/s^2 and kd (6,) 1/s.");

static PyObject *k_pose_acceleration(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[12];
    if (check_nargs(nargs, 12, "pose_acceleration") < 0) return NULL;
    Py_ssize_t n = vector_length(args[2], "qdot");
    if (n < 0) return NULL;
    const Spec specs[12] = {
        {"out", 6, VEC, 1},          {"frame_jacobian", 6, n, 0},     {"qdot", n, VEC, 0},
        {"position", 3, VEC, 0},     {"rotation", 3, 3, 0},           {"target_position", 3, VEC, 0},
        {"target_rotation", 3, 3, 0}, {"target_twist", 6, VEC, 0},
        {"target_acceleration", 6, VEC, 0}, {"drift", 6, VEC, 0},     {"kp", 6, VEC, 0},
        {"kd", 6, VEC, 0}};
    if (get_arrays(args, a, specs, 12) < 0) return NULL;
    double rot[9], target[9], rel[9], error[6];
    read3x3(&a[4], rot);
    read3x3(&a[6], target);
    for (int i = 0; i < 3; i++) /* R_d R^T */
        for (int j = 0; j < 3; j++)
            rel[3 * i + j] = target[3 * i] * rot[3 * j] + target[3 * i + 1] * rot[3 * j + 1] +
                             target[3 * i + 2] * rot[3 * j + 2];
    so3_log(rel, error + 3);
    for (int i = 0; i < 3; i++) error[i] = EL(a[5], i) - EL(a[3], i);
    for (int k = 0; k < 6; k++)
        EL(a[0], k) = row_acceleration(EL(a[7], k), row_dot(&a[1], k, &a[2]), EL(a[11], k),
                                       error[k], EL(a[10], k), EL(a[8], k), EL(a[9], k));
    release(a, 12);
    Py_RETURN_NONE;
}

PyDoc_STRVAR(serial_drift_doc,
"serial_drift(out, jacobian, qdot) -> None\n\n"
"Write Jdot qdot (6,) [m/s^2; rad/s^2] of a frame of a serial chain of 1-DoF joints into out,\n"
"from its world-aligned Jacobian (6, n) (rows linear, angular; columns numbered from the base,\n"
"zero for joints that do not move the frame) and qdot (n,) rad/s: with a_j = w_j qd_j,\n"
"b_j = v_j qd_j and W_j = sum_{i <= j} a_i, angular = sum_j W_{j-1} x a_j and linear =\n"
"sum_j (W_{j-1} + W_j) x b_j (clikqp.models.base.SerialDrift). O(n), no allocation.");

static void cross_add(const double u[3], const double v[3], double out[3]) {
    out[0] += u[1] * v[2] - u[2] * v[1];
    out[1] += u[2] * v[0] - u[0] * v[2];
    out[2] += u[0] * v[1] - u[1] * v[0];
}

static PyObject *k_serial_drift(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[3];
    if (check_nargs(nargs, 3, "serial_drift") < 0) return NULL;
    Py_ssize_t n = vector_length(args[2], "qdot");
    if (n < 0) return NULL;
    const Spec specs[3] = {{"out", 6, VEC, 1}, {"jacobian", 6, n, 0}, {"qdot", n, VEC, 0}};
    if (get_arrays(args, a, specs, 3) < 0) return NULL;
    Array J = a[1];
    double carried[3] = {0.0, 0.0, 0.0}, linear[3] = {0.0, 0.0, 0.0};
    double angular[3] = {0.0, 0.0, 0.0};
    for (Py_ssize_t j = 0; j < n; j++) {
        double rate = EL(a[2], j), turn[3], move[3], both[3];
        for (int r = 0; r < 3; r++) {
            move[r] = AT(J, r, j) * rate;
            turn[r] = AT(J, 3 + r, j) * rate;
        }
        cross_add(carried, turn, angular); /* the links before j turn joint j's axis */
        for (int r = 0; r < 3; r++) {
            both[r] = carried[r];
            carried[r] += turn[r];
            both[r] += carried[r]; /* W_{j-1} + W_j: the frame point moves by every joint <= j */
        }
        cross_add(both, move, linear);
    }
    for (int r = 0; r < 3; r++) {
        EL(a[0], r) = linear[r];
        EL(a[0], 3 + r) = angular[r];
    }
    release(a, 3);
    Py_RETURN_NONE;
}

PyDoc_STRVAR(hold_step_doc,
"hold_step(q, qdot, qddot, dt) -> bool\n\n"
"Advance the state (q, qdot) (n,) [rad, rad/s] by qddot (n,) rad/s^2 held over dt s, in place:\n"
"q += (qdot + dt/2 qddot) dt, qdot += dt qddot (the zero-order hold), and return True; return\n"
"False, q and qdot untouched, if qddot or the stepped state has a NaN or infinite entry.");

static PyObject *k_hold_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[3];
    double dt;
    if (check_nargs(nargs, 4, "hold_step") < 0 || get_double(args[3], &dt, "dt") < 0)
        return NULL;
    Py_ssize_t n = vector_length(args[0], "q");
    if (n < 0) return NULL;
    const Spec specs[3] = {{"q", n, VEC, 1}, {"qdot", n, VEC, 1}, {"qddot", n, VEC, 0}};
    if (get_arrays(args, a, specs, 3) < 0) return NULL;
    Array q = a[0], qdot = a[1], qddot = a[2];
    double half = 0.5 * dt;
    int finite = 1;
    /* The step is computed twice (the same operations): checked first, written after. */
    for (Py_ssize_t i = 0; i < n; i++) {
        double v = EL(qdot, i), acc = EL(qddot, i);
        finite &= isfinite(acc) && isfinite(EL(q, i) + (v + half * acc) * dt) &&
                  isfinite(v + dt * acc);
    }
    if (finite) {
        for (Py_ssize_t i = 0; i < n; i++) {
            double v = EL(qdot, i), acc = EL(qddot, i);
            EL(q, i) += (v + half * acc) * dt;
            EL(qdot, i) = v + dt * acc;
        }
    }
    release(a, 3);
    return PyBool_FromLong(finite);
}

/* ---- chain_step: the whole velocity-level step of a frozen stack in one call ---------------
 *
 * A kinematic tree of 1-DoF joints (revolute or prismatic, q[k] the k-th joint's coordinate,
 * parents before children), pose tasks on frames of it (log orientation error), an objective
 * with a constant diagonal Hessian and an affine gradient, and a joint box from position and
 * velocity limits: forward kinematics and world-aligned frame Jacobians, the task rows, the
 * normal equations, the box, and the box-constrained QP solved exactly by a primal active set
 * warm started from the last step's. reference.chain_step is its numpy definition. */

#define CHAIN_JOINT_COLS 17 /* parent, type, axis (3), placement rotation (9), translation (3) */
#define CHAIN_TASK_COLS 25  /* parent joint, placement rotation (9), translation (3), gains (6),
                               row weights (6) */
#define CHAIN_MAX_JOINTS 64
#define CHAIN_MAX_TASKS 8

/* An integer-valued table entry in [low, high], or -2 with ValueError set. */
static int chain_index(double value, int low, int high, const char *what, Py_ssize_t row) {
    if (!(value >= low && value <= high) || value != floor(value)) {
        PyErr_Format(PyExc_ValueError, "%s of row %zd must be an integer in [%d, %d]", what, row,
                     low, high);
        return -2;
    }
    return (int)value;
}

/* c = a b for row-major 3 x 3 matrices; t = a v. */
static void mul33(const double *a, const double *b, double *c) {
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            c[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
}
static void mul3(const double *a, const double *v, double *t) {
    for (int i = 0; i < 3; i++) t[i] = a[3 * i] * v[0] + a[3 * i + 1] * v[1] + a[3 * i + 2] * v[2];
}

/* The box QP min 1/2 x'Hx + g'x, lo <= x <= hi (H n x n SPD, row-major), by a primal active set
 * from x = the bounds of the warm set `side` (-1 lower, +1 upper, 0 free), free variables at 0
 * clipped into the box. Returns 0 solved, 3 over the iteration limit, 4 H not positive definite
 * on the free set. side holds the final working set. */
static int box_qp(const double *H, const double *g, const double *lo, const double *hi,
                  Py_ssize_t n, double *x, int *side, double *m, double *r, Py_ssize_t *idx) {
    for (Py_ssize_t i = 0; i < n; i++) {
        if (lo[i] == hi[i]) side[i] = 2; /* fixed: never released */
        else if (side[i] == -1 && isfinite(lo[i])) side[i] = -1;
        else if (side[i] == 1 && isfinite(hi[i])) side[i] = 1;
        else side[i] = 0;
        x[i] = side[i] == -1 || side[i] == 2 ? lo[i] : side[i] == 1 ? hi[i]
               : (0.0 < lo[i] ? lo[i] : 0.0 > hi[i] ? hi[i] : 0.0);
    }
    double scale = 1.0;
    for (Py_ssize_t i = 0; i < n; i++) {
        if (fabs(g[i]) > scale) scale = fabs(g[i]);
        if (H[i * n + i] > scale) scale = H[i * n + i];
    }
    const double dual_tol = 1e-13 * scale;
    const int max_iterations = 4 * (int)n + 20;
    int at_minimum = 0;
    for (int iteration = 0; iteration < max_iterations; iteration++) {
        if (!at_minimum) {
            /* Newton step on the free variables: H_FF (x_F + p) = -(g_F + H_FW x_W). */
            Py_ssize_t k = 0;
            for (Py_ssize_t i = 0; i < n; i++)
                if (side[i] == 0) idx[k++] = i;
            for (Py_ssize_t a = 0; a < k; a++) {
                Py_ssize_t i = idx[a];
                double v = g[i];
                for (Py_ssize_t j = 0; j < n; j++)
                    if (side[j] != 0) v += H[i * n + j] * x[j];
                r[a] = -v;
                for (Py_ssize_t b = 0; b < k; b++) m[a * k + b] = H[i * n + idx[b]];
            }
            if (k > 0) {
                if (!cholesky(m, k)) return 4;
                cholesky_solve(m, r, k);
            }
            /* The longest step towards that minimiser that stays in the box. */
            double alpha = 1.0;
            Py_ssize_t blocking = -1;
            int blocking_side = 0;
            for (Py_ssize_t a = 0; a < k; a++) {
                Py_ssize_t i = idx[a];
                double p = r[a] - x[i];
                if (p < 0.0 && r[a] < lo[i]) {
                    double s = (lo[i] - x[i]) / p;
                    if (s < alpha) { alpha = s; blocking = i; blocking_side = -1; }
                } else if (p > 0.0 && r[a] > hi[i]) {
                    double s = (hi[i] - x[i]) / p;
                    if (s < alpha) { alpha = s; blocking = i; blocking_side = 1; }
                }
            }
            if (alpha < 0.0) alpha = 0.0;
            for (Py_ssize_t a = 0; a < k; a++) {
                Py_ssize_t i = idx[a];
                x[idx[a]] = blocking < 0 ? r[a] : x[i] + alpha * (r[a] - x[i]);
                if (x[i] < lo[i]) x[i] = lo[i]; /* rounding only: the step kept the box */
                if (x[i] > hi[i]) x[i] = hi[i];
            }
            if (blocking >= 0) {
                side[blocking] = blocking_side;
                x[blocking] = blocking_side < 0 ? lo[blocking] : hi[blocking];
                continue;
            }
            at_minimum = 1;
        }
        /* At the minimiser on the working set: release the bound of the most negative
         * multiplier (the gradient pushing the variable back into the box), if any. */
        Py_ssize_t release_index = -1;
        double worst = -dual_tol;
        for (Py_ssize_t i = 0; i < n; i++) {
            if (side[i] != -1 && side[i] != 1) continue;
            double gradient = g[i];
            for (Py_ssize_t j = 0; j < n; j++) gradient += H[i * n + j] * x[j];
            double multiplier = side[i] == -1 ? gradient : -gradient;
            if (multiplier < worst) { worst = multiplier; release_index = i; }
        }
        if (release_index < 0) return 0;
        side[release_index] = 0;
        at_minimum = 0;
    }
    return 3;
}

PyDoc_STRVAR(chain_step_doc,
"chain_step(out, q, frozen, targets) -> int\n\n"
"One velocity-level step of a frozen stack on a tree of n 1-DoF joints and t pose tasks.\n"
"out (n + 5, n): row 0 the QP's minimiser qdot rad/s, row 1 the working set (-1 lower bound,\n"
"+1 upper, 0 free, 2 fixed; read as the warm start), rows 2 .. n + 1 the Hessian H, then g,\n"
"lower, upper. q (n,) rad or m. frozen (2 + 25 n + 25 t,): n, t, then the joints (n, 17):\n"
"parent joint (-1: the world), type (0 revolute, 1 prismatic), unit axis (3), placement in\n"
"the parent (rotation (9, row-major), translation (3)); the tasks (t, 25): the frame's parent\n"
"joint, the frame's placement in it (9 + 3), gains (6) 1/s, row weights (6); the objective\n"
"(3, n): Hessian diagonal, slope, offset (linear term slope * q - offset); the box (5, n):\n"
"position lower, upper, velocity lower, upper, position scale (gain / dt). targets: a tuple\n"
"of t tuples, each task's target position (3,), rotation (3, 3) and twist (6,). Returns 0\n"
"solved, 1 q or a target not finite, 2 bounds that conflict (lower > upper, or NaN), 3\n"
"active-set iteration limit, 4 H not positive definite (rows 0 and 1 are then unchanged).");

static PyObject *k_chain_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (check_nargs(nargs, 4, "chain_step") < 0) return NULL;
    Py_ssize_t n = vector_length(args[1], "q");
    if (n < 0) return NULL;
    if (n < 1 || n > CHAIN_MAX_JOINTS) {
        PyErr_Format(PyExc_ValueError, "q must have 1 to %d joints, got %zd", CHAIN_MAX_JOINTS, n);
        return NULL;
    }
    Py_ssize_t size = vector_length(args[2], "frozen");
    if (size < 0) return NULL;
    Py_ssize_t nt = (size - 2 - 25 * n) / 25;
    if (size < 2 + 25 * n || (size - 2 - 25 * n) % 25 != 0 || nt > CHAIN_MAX_TASKS) {
        PyErr_Format(PyExc_ValueError,
                     "frozen must have 2 + 25 n + 25 t values (n = %zd joints, t <= %d tasks), "
                     "got %zd", n, CHAIN_MAX_TASKS, size);
        return NULL;
    }
    if (!PyTuple_Check(args[3]) || PyTuple_GET_SIZE(args[3]) != nt) {
        PyErr_Format(PyExc_TypeError, "targets must be a tuple of %zd tuples", nt);
        return NULL;
    }
    Array a[3], t[3 * CHAIN_MAX_TASKS];
    const Spec specs[3] = {{"out", n + 5, n, 1}, {"q", n, VEC, 0}, {"frozen", size, VEC, 0}};
    if (get_arrays(args, a, specs, 3) < 0) return NULL;
    const double *fz = a[2].p;
    if (a[2].rs != 1 || fz[0] != (double)n || fz[1] != (double)nt) {
        release(a, 3);
        PyErr_Format(PyExc_ValueError,
                     "frozen must be contiguous and start with n = %zd and t = %zd", n, nt);
        return NULL;
    }
    static const char *target_names[3] = {"target position", "target rotation", "target twist"};
    const Py_ssize_t target_rows[3] = {3, 3, 6}, target_cols[3] = {VEC, 3, VEC};
    for (Py_ssize_t s = 0; s < nt; s++) {
        PyObject *item = PyTuple_GET_ITEM(args[3], s);
        if (!PyTuple_Check(item) || PyTuple_GET_SIZE(item) != 3) {
            release(t, (int)(3 * s));
            release(a, 3);
            PyErr_Format(PyExc_TypeError, "targets[%zd] must be a tuple of 3 arrays", s);
            return NULL;
        }
        for (int k = 0; k < 3; k++) {
            if (get_array(PyTuple_GET_ITEM(item, k), &t[3 * s + k], target_rows[k],
                          target_cols[k], 0, target_names[k]) < 0) {
                release(t, (int)(3 * s + k));
                release(a, 3);
                return NULL;
            }
        }
    }
    Array out = a[0], q = a[1];
    const double *joints = fz + 2, *tasks = joints + 17 * n, *objective = tasks + 25 * nt,
                 *box = objective + 3 * n;
#define JT(k, c) joints[(k) * CHAIN_JOINT_COLS + (c)]
#define TT(k, c) tasks[(k) * CHAIN_TASK_COLS + (c)]
#define OB(r, i) objective[(r) * n + (i)]
#define BX(r, i) box[(r) * n + (i)]
    int status = 0;
    double R[CHAIN_MAX_JOINTS][9], origin[CHAIN_MAX_JOINTS][3], axis[CHAIN_MAX_JOINTS][3];
    int parent[CHAIN_MAX_JOINTS], prismatic[CHAIN_MAX_JOINTS];
    double H[CHAIN_MAX_JOINTS * CHAIN_MAX_JOINTS], g[CHAIN_MAX_JOINTS];
    double lo[CHAIN_MAX_JOINTS], hi[CHAIN_MAX_JOINTS], x[CHAIN_MAX_JOINTS];
    double m[CHAIN_MAX_JOINTS * CHAIN_MAX_JOINTS], r[CHAIN_MAX_JOINTS];
    double J[6][CHAIN_MAX_JOINTS];
    Py_ssize_t idx[CHAIN_MAX_JOINTS];
    int side[CHAIN_MAX_JOINTS];
    for (Py_ssize_t k = 0; k < n; k++) {
        if (!isfinite(EL(q, k))) status = 1;
        parent[k] = chain_index(JT(k, 0), -1, (int)k - 1, "joints parent", k);
        if (parent[k] == -2) goto error;
        prismatic[k] = chain_index(JT(k, 1), 0, 1, "joints type", k);
        if (prismatic[k] == -2) goto error;
    }
    for (Py_ssize_t k = 0; k < 3 * nt && !status; k++)
        for (Py_ssize_t i = 0; i < t[k].rows; i++)
            for (Py_ssize_t j = 0; j < t[k].cols; j++)
                if (!isfinite(AT(t[k], i, j))) status = 1;
    if (status) goto done;
    /* Forward kinematics: each joint's rotation, origin and world axis at q. */
    for (Py_ssize_t k = 0; k < n; k++) {
        double place[9], base[9], shift[3], u[3];
        for (int c = 0; c < 9; c++) place[c] = JT(k, 5 + c);
        for (int c = 0; c < 3; c++) u[c] = JT(k, 2 + c);
        if (parent[k] < 0) {
            memcpy(base, place, sizeof base);
            for (int c = 0; c < 3; c++) origin[k][c] = JT(k, 14 + c);
        } else {
            const int p = parent[k];
            double tp[3] = {JT(k, 14), JT(k, 15), JT(k, 16)};
            mul33(R[p], place, base);
            mul3(R[p], tp, shift);
            for (int c = 0; c < 3; c++) origin[k][c] = origin[p][c] + shift[c];
        }
        mul3(base, u, axis[k]);
        const double qk = EL(q, k);
        if (prismatic[k]) {
            memcpy(R[k], base, sizeof base);
            for (int c = 0; c < 3; c++) origin[k][c] += qk * axis[k][c];
        } else { /* base Rot(u, qk), Rodrigues: cos I + sin [u]x + (1 - cos) u u^T */
            const double s = sin(qk), c = cos(qk), c1 = 1.0 - c;
            const double rot[9] = {c + c1 * u[0] * u[0], c1 * u[0] * u[1] - s * u[2],
                                   c1 * u[0] * u[2] + s * u[1], c1 * u[1] * u[0] + s * u[2],
                                   c + c1 * u[1] * u[1], c1 * u[1] * u[2] - s * u[0],
                                   c1 * u[2] * u[0] - s * u[1], c1 * u[2] * u[1] + s * u[0],
                                   c + c1 * u[2] * u[2]};
            mul33(base, rot, R[k]);
        }
    }
    /* Task rows into the normal equations. */
    memset(H, 0, sizeof(double) * (size_t)(n * n));
    memset(g, 0, sizeof(double) * (size_t)n);
    for (Py_ssize_t s = 0; s < nt; s++) {
        int p = chain_index(TT(s, 0), -1, (int)n - 1, "tasks parent", s);
        if (p == -2) goto error;
        double place[9], tf[3], Rf[9], pf[3], rel[9], w[3], v[6], Rd[9];
        for (int c = 0; c < 9; c++) place[c] = TT(s, 1 + c);
        for (int c = 0; c < 3; c++) tf[c] = TT(s, 10 + c);
        if (p < 0) {
            memcpy(Rf, place, sizeof place);
            memcpy(pf, tf, sizeof tf);
        } else {
            mul33(R[p], place, Rf);
            mul3(R[p], tf, pf);
            for (int c = 0; c < 3; c++) pf[c] += origin[p][c];
        }
        read3x3(&t[3 * s + 1], Rd);
        for (int i = 0; i < 3; i++) /* R_d R_f^T */
            for (int j = 0; j < 3; j++)
                rel[3 * i + j] = Rd[3 * i] * Rf[3 * j] + Rd[3 * i + 1] * Rf[3 * j + 1] +
                                 Rd[3 * i + 2] * Rf[3 * j + 2];
        so3_log(rel, w);
        for (int i = 0; i < 3; i++) {
            v[i] = EL(t[3 * s + 2], i) + TT(s, 13 + i) * (EL(t[3 * s], i) - pf[i]);
            v[3 + i] = EL(t[3 * s + 2], 3 + i) + TT(s, 16 + i) * w[i];
        }
        for (int i = 0; i < 6; i++)
            for (Py_ssize_t j = 0; j < n; j++) J[i][j] = 0.0;
        for (int j = p; j >= 0; j = parent[j]) { /* the joints on the frame's path */
            const double *u = axis[j];
            if (prismatic[j]) {
                for (int c = 0; c < 3; c++) J[c][j] = u[c];
            } else {
                double d[3] = {pf[0] - origin[j][0], pf[1] - origin[j][1], pf[2] - origin[j][2]};
                J[0][j] = u[1] * d[2] - u[2] * d[1];
                J[1][j] = u[2] * d[0] - u[0] * d[2];
                J[2][j] = u[0] * d[1] - u[1] * d[0];
                for (int c = 0; c < 3; c++) J[3 + c][j] = u[c];
            }
        }
        for (int row = 0; row < 6; row++) {
            const double weight = TT(s, 19 + row);
            if (weight == 0.0) continue;
            for (Py_ssize_t i = 0; i < n; i++) {
                const double wji = weight * J[row][i];
                if (wji == 0.0) continue;
                g[i] -= wji * v[row];
                for (Py_ssize_t j = i; j < n; j++) H[i * n + j] += wji * J[row][j];
            }
        }
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        const double qi = EL(q, i);
        for (Py_ssize_t j = 0; j < i; j++) H[i * n + j] = H[j * n + i];
        H[i * n + i] += OB(0, i);
        g[i] += OB(1, i) * qi - OB(2, i);
        /* The box: the position limits over the step, within the velocity limits. */
        double low = BX(4, i) * (BX(0, i) - qi);
        double high = BX(4, i) * (BX(1, i) - qi);
        if (BX(2, i) > low) low = BX(2, i); /* a NaN bound stays NaN */
        if (BX(3, i) < high) high = BX(3, i);
        lo[i] = low;
        hi[i] = high;
        if (!(low <= high)) status = 2;
        double sv = AT(out, 1, i);
        side[i] = sv == -1.0 ? -1 : sv == 1.0 ? 1 : 0;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        for (Py_ssize_t j = 0; j < n; j++) AT(out, 2 + i, j) = H[i * n + j];
        AT(out, n + 2, i) = g[i];
        AT(out, n + 3, i) = lo[i];
        AT(out, n + 4, i) = hi[i];
        if (!isfinite(g[i])) status = 1;
    }
    if (status) goto done;
    status = box_qp(H, g, lo, hi, n, x, side, m, r, idx);
    if (status == 0)
        for (Py_ssize_t i = 0; i < n; i++) {
            AT(out, 0, i) = x[i];
            AT(out, 1, i) = (double)side[i];
        }
done:
    release(t, (int)(3 * nt));
    release(a, 3);
    return PyLong_FromLong(status);
error:
    release(t, (int)(3 * nt));
    release(a, 3);
    return NULL;
#undef JT
#undef TT
#undef OB
#undef BX
}

PyDoc_STRVAR(pose_target_doc,
"pose_target(out_position, out_rotation, out_twist, out_acceleration, position, rotation,\n"
"            twist, acceleration, tolerance) -> bool\n\n"
"Copy a pose target (position (3,), rotation (3, 3), twist (6,), acceleration (6,)) into the\n"
"outputs of the same shapes and return True if every entry is finite and the rotation's\n"
"orthonormality residual (|c0.c0 - 1| + |c1.c1 - 1| + |c0.c1| + the three |c0 x c1 - c2|,\n"
"c_i its columns) is at most tolerance; else return False, the outputs untouched.");

static PyObject *k_pose_target(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    Array a[8];
    double tolerance;
    if (check_nargs(nargs, 9, "pose_target") < 0 ||
        get_double(args[8], &tolerance, "tolerance") < 0)
        return NULL;
    const Spec specs[8] = {{"out_position", 3, VEC, 1}, {"out_rotation", 3, 3, 1},
                           {"out_twist", 6, VEC, 1},    {"out_acceleration", 6, VEC, 1},
                           {"position", 3, VEC, 0},     {"rotation", 3, 3, 0},
                           {"twist", 6, VEC, 0},        {"acceleration", 6, VEC, 0}};
    if (get_arrays(args, a, specs, 8) < 0) return NULL;
    const Array R = a[5];
    double r[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) r[3 * i + j] = AT(R, i, j);
    /* columns c0 = (r0, r3, r6), c1 = (r1, r4, r7), c2 = (r2, r5, r8) */
    double residual =
        fabs(r[0] * r[0] + r[3] * r[3] + r[6] * r[6] - 1.0) +
        fabs(r[1] * r[1] + r[4] * r[4] + r[7] * r[7] - 1.0) +
        fabs(r[0] * r[1] + r[3] * r[4] + r[6] * r[7]) + fabs(r[3] * r[7] - r[6] * r[4] - r[2]) +
        fabs(r[6] * r[1] - r[0] * r[7] - r[5]) + fabs(r[0] * r[4] - r[3] * r[1] - r[8]);
    int ok = all_finite(&a[4]) && all_finite(&a[6]) && all_finite(&a[7]) &&
             residual <= tolerance; /* a NaN or infinite entry of R makes the residual NaN */
    for (int i = 0; ok && i < 9; i++) ok = isfinite(r[i]) != 0;
    if (ok) {
        for (int i = 0; i < 3; i++) {
            EL(a[0], i) = EL(a[4], i);
            for (int j = 0; j < 3; j++) AT(a[1], i, j) = r[3 * i + j];
        }
        for (int i = 0; i < 6; i++) {
            EL(a[2], i) = EL(a[6], i);
            EL(a[3], i) = EL(a[7], i);
        }
    }
    release(a, 8);
    return PyBool_FromLong(ok);
}

static PyMethodDef methods[] = {
    {"log3", (PyCFunction)(void (*)(void))k_log3, METH_FASTCALL, log3_doc},
    {"pose_velocity", (PyCFunction)(void (*)(void))k_pose_velocity, METH_FASTCALL,
     pose_velocity_doc},
    {"axis_velocity", (PyCFunction)(void (*)(void))k_axis_velocity, METH_FASTCALL,
     axis_velocity_doc},
    {"normal_equations", (PyCFunction)(void (*)(void))k_normal_equations, METH_FASTCALL,
     normal_equations_doc},
    {"affine", (PyCFunction)(void (*)(void))k_affine, METH_FASTCALL, affine_doc},
    {"position_bounds", (PyCFunction)(void (*)(void))k_position_bounds, METH_FASTCALL,
     position_bounds_doc},
    {"clamp_bounds", (PyCFunction)(void (*)(void))k_clamp_bounds, METH_FASTCALL,
     clamp_bounds_doc},
    {"clip_finite", (PyCFunction)(void (*)(void))k_clip_finite, METH_FASTCALL, clip_finite_doc},
    {"euler_step", (PyCFunction)(void (*)(void))k_euler_step, METH_FASTCALL, euler_step_doc},
    {"polish_qp", (PyCFunction)(void (*)(void))k_polish_qp, METH_FASTCALL, polish_qp_doc},
    {"dh_kinematics", (PyCFunction)(void (*)(void))k_dh_kinematics, METH_FASTCALL,
     dh_kinematics_doc},
    {"qp_check", (PyCFunction)(void (*)(void))k_qp_check, METH_FASTCALL, qp_check_doc},
    {"low_rank_minimiser", (PyCFunction)(void (*)(void))k_low_rank_minimiser, METH_FASTCALL,
     low_rank_minimiser_doc},
    {"viable_bounds", (PyCFunction)(void (*)(void))k_viable_bounds, METH_FASTCALL,
     viable_bounds_doc},
    {"position_acceleration", (PyCFunction)(void (*)(void))k_position_acceleration,
     METH_FASTCALL, position_acceleration_doc},
    {"pose_acceleration", (PyCFunction)(void (*)(void))k_pose_acceleration, METH_FASTCALL,
     pose_acceleration_doc},
    {"serial_drift", (PyCFunction)(void (*)(void))k_serial_drift, METH_FASTCALL,
     serial_drift_doc},
    {"hold_step", (PyCFunction)(void (*)(void))k_hold_step, METH_FASTCALL, hold_step_doc},
    {"chain_step", (PyCFunction)(void (*)(void))k_chain_step, METH_FASTCALL, chain_step_doc},
    {"pose_target", (PyCFunction)(void (*)(void))k_pose_target, METH_FASTCALL, pose_target_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "clikqp.kernels._compiled",
    "Compiled kernels of the CLIK step (see clikqp/kernels/reference.py for their meaning).",
    -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__compiled(void) {
    import_array(); /* numpy's C API (numpy_view); returns NULL with ImportError on failure */
    return PyModule_Create(&module);
}
