/* The 1 kHz part of the impedance law (paper eq. 2) in C: the same arithmetic as
 * primlafd_ros.core.control.impedance.ImpedanceController.update, without numpy's per-call overhead
 * (about twenty small-array operations per cycle there). Optional: primlafd_ros.compiled_law
 * falls back to the numpy law where this extension was not built; test_controller.py checks
 * that both give the same torques.
 *
 * torques(tau, jacobian, qd, position, rotation, target_position, target_rotation, k, d,
 *         gravity, torque_limit) -> None
 *
 *   tau = clip(Jl^T F_local + g, -limit, limit),  Jl = blockdiag(Rd, Rd)^T J,
 *   F_local = -k * blockdiag(Rd, Rd)^T [x - x_d; log(R Rd^T)] - d * (Jl qd)
 *
 * Every argument is a C-contiguous float64 buffer; n = len(tau) joints, jacobian is (6, n)
 * [linear; angular], rotations are 3x3 row-major; tau is written in place.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#define MAX_JOINTS 16
#define NEAR_HALF_TURN 1e-2   /* core.control.impedance.NEAR_HALF_TURN (the module exports it: a test compares) */

static const char *NAMES[] = {"tau", "jacobian", "qd", "position", "rotation", "target_position",
                              "target_rotation", "k", "d", "gravity", "torque_limit"};
enum { TAU, JAC, QD, POS, ROT, TPOS, TROT, K, D, GRAV, LIMIT, NARGS };

/* log(R Rd^T) as an axis-angle vector, exactly as core.impedance.orientation_error */
static void orientation_error(const double *r, const double *rd, double *out) {
    double e[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            e[3 * i + j] = r[3 * i] * rd[3 * j] + r[3 * i + 1] * rd[3 * j + 1] + r[3 * i + 2] * rd[3 * j + 2];
    double c = (e[0] + e[4] + e[8] - 1.0) / 2.0;
    if (c > 1.0) c = 1.0;
    if (c < -1.0) c = -1.0;
    double angle = acos(c);
    double v0 = e[7] - e[5], v1 = e[2] - e[6], v2 = e[3] - e[1];
    if (angle < 1e-7) {
        out[0] = 0.5 * v0; out[1] = 0.5 * v1; out[2] = 0.5 * v2;
    } else if (M_PI - angle < NEAR_HALF_TURN) {
        /* the axis from the symmetric part through its largest component; the sign from v */
        int k = 0;
        for (int i = 1; i < 3; i++)
            if (e[4 * i] > e[4 * k]) k = i;
        double a = (e[4 * k] - c) / (1.0 - c);
        double nk = sqrt(a > 0.0 ? a : 0.0);
        double axis[3];
        for (int j = 0; j < 3; j++)
            axis[j] = (e[3 * k + j] + e[3 * j + k]) / (2.0 * (1.0 - c) * nk);
        axis[k] = nk;
        double scale = (axis[0] * v0 + axis[1] * v1 + axis[2] * v2) >= 0.0 ? angle : -angle;
        for (int j = 0; j < 3; j++)
            out[j] = scale * axis[j];
    } else {
        double s = angle / (2.0 * sin(angle));
        out[0] = s * v0; out[1] = s * v1; out[2] = s * v2;
    }
}

static PyObject *torques(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != NARGS) {
        PyErr_Format(PyExc_TypeError, "torques() takes %d arguments (%zd given)", NARGS, nargs);
        return NULL;
    }
    Py_buffer b[NARGS];
    int got = 0;
    PyObject *result = NULL;
    for (; got < NARGS; got++) {
        int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (got == TAU ? PyBUF_WRITABLE : 0);
        if (PyObject_GetBuffer(args[got], &b[got], flags) < 0) {
            PyErr_Clear();
            PyErr_Format(PyExc_TypeError, "torques(): %s must be a C-contiguous%s float64 array",
                         NAMES[got], got == TAU ? ", writable" : "");
            goto done;
        }
        if (b[got].itemsize != 8 || !b[got].format || strcmp(b[got].format, "d") != 0) {
            got++;
            PyErr_Format(PyExc_TypeError, "torques(): %s must be float64", NAMES[got - 1]);
            goto done;
        }
    }
    Py_ssize_t n = b[TAU].len / 8;
    const Py_ssize_t want[NARGS] = {n, 6 * n, n, 3, 9, 3, 9, 6, 6, n, n};
    if (n < 1 || n > MAX_JOINTS) {
        PyErr_Format(PyExc_ValueError, "torques(): tau has %zd joints (1 to %d)", n, MAX_JOINTS);
        goto done;
    }
    for (int i = 0; i < NARGS; i++)
        if (b[i].len / 8 != want[i]) {
            PyErr_Format(PyExc_ValueError, "torques(): %s has %zd elements, expected %zd", NAMES[i],
                         b[i].len / 8, want[i]);
            goto done;
        }
    {
        double *tau = (double *)b[TAU].buf;
        const double *jac = b[JAC].buf, *qd = b[QD].buf, *x = b[POS].buf, *r = b[ROT].buf,
                     *xd = b[TPOS].buf, *rd = b[TROT].buf, *k = b[K].buf, *d = b[D].buf,
                     *g = b[GRAV].buf, *lim = b[LIMIT].buf;
        double jl[6 * MAX_JOINTS], err6[6], loc[6], f[6];
        /* Jl = blockdiag(Rd^T, Rd^T) J */
        for (int blk = 0; blk < 2; blk++)
            for (int i = 0; i < 3; i++)
                for (Py_ssize_t j = 0; j < n; j++) {
                    const double *col = jac + 3 * blk * n + j;
                    jl[(3 * blk + i) * n + j] = rd[i] * col[0] + rd[3 + i] * col[n] + rd[6 + i] * col[2 * n];
                }
        err6[0] = x[0] - xd[0]; err6[1] = x[1] - xd[1]; err6[2] = x[2] - xd[2];
        orientation_error(r, rd, err6 + 3);
        for (int blk = 0; blk < 2; blk++)
            for (int i = 0; i < 3; i++) {
                const double *e = err6 + 3 * blk;
                loc[3 * blk + i] = rd[i] * e[0] + rd[3 + i] * e[1] + rd[6 + i] * e[2];
            }
        for (int i = 0; i < 6; i++) {
            double v = 0.0;
            for (Py_ssize_t j = 0; j < n; j++) v += jl[i * n + j] * qd[j];
            f[i] = -k[i] * loc[i] - d[i] * v;
        }
        for (Py_ssize_t j = 0; j < n; j++) {
            double t = 0.0;
            for (int i = 0; i < 6; i++) t += jl[i * n + j] * f[i];
            t += g[j];
            if (t < -lim[j]) t = -lim[j];
            if (t > lim[j]) t = lim[j];
            tau[j] = t;
        }
    }
    Py_INCREF(Py_None);
    result = Py_None;
done:
    for (int i = 0; i < got; i++) PyBuffer_Release(&b[i]);
    return result;
}

static PyMethodDef METHODS[] = {
    {"torques", (PyCFunction)(void (*)(void))torques, METH_FASTCALL,
     "torques(tau, jacobian, qd, position, rotation, target_position, target_rotation, k, d, gravity, "
     "torque_limit): eq. 2's joint torques written into tau (float64 C-contiguous arrays)."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef MODULE = {PyModuleDef_HEAD_INIT, "_impedance",
                                    "The impedance law's 1 kHz arithmetic in C (see primlafd_ros.compiled_law).",
                                    -1, METHODS};

PyMODINIT_FUNC PyInit__impedance(void) {
    PyObject *m = PyModule_Create(&MODULE);
    if (m != NULL && PyModule_AddObject(m, "NEAR_HALF_TURN", PyFloat_FromDouble(NEAR_HALF_TURN)) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
