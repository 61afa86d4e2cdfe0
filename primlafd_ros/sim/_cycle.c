/* The simulated cell's 1 kHz MuJoCo calls and the small-array arithmetic around them, in C:
 * the same steps as the Python paths of primlafd_ros.sim.simulator.Simulator.step (torque clamp,
 * mj_step, NaN check, brake pose), sim.ft_sensor.ForceTorqueSensor.update (tool-weight
 * compensation, the 50 Hz Butterworth) and sim.arm_model.MujocoArmModel.state (kinematics,
 * Jacobian, g(q)), without numpy's and the bindings' per-call overhead. Optional: where it was not
 * built, primlafd_ros.sim.compiled_cycle falls back to those Python paths; test_compiled_cycle.py checks
 * that both give the same states.
 *
 * MuJoCo is called through function pointers taken from the libmujoco the `mujoco` package
 * loaded (ctypes, in compiled_cycle.py), on the mjModel / mjData addresses of its objects; this
 * file needs no MuJoCo header. Every array is a C-contiguous float64 buffer, most of them views
 * onto the MjData's own memory.
 *
 * physics_step(mj_step, model, data, tau, torque_min, torque_max, ctrl, qpos, hold_q) -> int
 *   ctrl = clip(tau, torque_min, torque_max); mj_step; hold_q = qpos.
 *   0: stepped; 1: tau not finite (nothing done); 2: the state became NaN after the step.
 * ft_update(reading, rotation, gravity_map, weight, filter_matrix, filter_state, wrench) -> None
 *   contact = -reading - W (R^T weight); [y; z0; z1] = M [contact; z0; z1]; wrench = y.
 * arm_state(mj_kinematics, mj_comPos, mj_jacSite, mj_rne, model, data, q, qpos, site_xpos,
 *           site_xmat, position, rotation, jacobian, gravity, inertia_q, site, tolerance_sq) -> bool
 *   qpos = q; mj_kinematics; mj_comPos; mj_jacSite(jacobian[:3], jacobian[3:]); mj_rne(acc=0)
 *   (qvel of that MjData is zero: g(q)); position, rotation = the site's pose.
 *   True when |q - inertia_q|^2 > tolerance_sq (the task-space inertia is due for a refresh).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

typedef void (*mj_md_fn)(const void *m, void *d);
typedef void (*mj_jacsite_fn)(const void *m, const void *d, double *jacp, double *jacr, int site);
typedef void (*mj_rne_fn)(const void *m, void *d, int flg_acc, double *result);

/* Acquire n float64 C-contiguous buffers; on failure release what was taken and raise. */
static int get_buffers(const char *fn, const char *const *names, PyObject *const *args, int n,
                       Py_buffer *b, unsigned writable_mask) {
    for (int i = 0; i < n; i++) {
        int w = (writable_mask >> i) & 1u;
        if (PyObject_GetBuffer(args[i], &b[i], PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (w ? PyBUF_WRITABLE : 0)) < 0) {
            PyErr_Clear();
            PyErr_Format(PyExc_TypeError, "%s(): %s must be a C-contiguous%s float64 array", fn, names[i],
                         w ? ", writable" : "");
            for (int j = 0; j < i; j++) PyBuffer_Release(&b[j]);
            return -1;
        }
        if (b[i].itemsize != 8 || !b[i].format || strcmp(b[i].format, "d") != 0) {
            PyErr_Format(PyExc_TypeError, "%s(): %s must be float64", fn, names[i]);
            for (int j = 0; j <= i; j++) PyBuffer_Release(&b[j]);
            return -1;
        }
    }
    return 0;
}

static void release(Py_buffer *b, int n) {
    for (int i = 0; i < n; i++) PyBuffer_Release(&b[i]);
}

static int check_len(const char *fn, const char *const *names, const Py_buffer *b, const Py_ssize_t *want,
                     int n) {
    for (int i = 0; i < n; i++)
        if (b[i].len / 8 != want[i]) {
            PyErr_Format(PyExc_ValueError, "%s(): %s has %zd elements, expected %zd", fn, names[i], b[i].len / 8,
                         want[i]);
            return -1;
        }
    return 0;
}

static int get_pointers(PyObject *const *args, int n, void **out) {
    for (int i = 0; i < n; i++) {
        out[i] = PyLong_AsVoidPtr(args[i]);
        if (out[i] == NULL) {
            if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "null MuJoCo pointer");
            return -1;
        }
    }
    return 0;
}

static const char *STEP_NAMES[] = {"tau", "torque_min", "torque_max", "ctrl", "qpos", "hold_q"};
enum { S_TAU, S_MIN, S_MAX, S_CTRL, S_QPOS, S_HOLD, S_N };

static PyObject *physics_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 3 + S_N) {
        PyErr_Format(PyExc_TypeError, "physics_step() takes %d arguments (%zd given)", 3 + S_N, nargs);
        return NULL;
    }
    void *p[3];
    if (get_pointers(args, 3, p) < 0) return NULL;
    Py_buffer b[S_N];
    if (get_buffers("physics_step", STEP_NAMES, args + 3, S_N, b, (1u << S_CTRL) | (1u << S_HOLD)) < 0) return NULL;
    Py_ssize_t nu = b[S_TAU].len / 8, nq = b[S_QPOS].len / 8;
    const Py_ssize_t want[S_N] = {nu, nu, nu, nu, nq, nq};
    if (check_len("physics_step", STEP_NAMES, b, want, S_N) < 0) {
        release(b, S_N);
        return NULL;
    }
    const double *tau = b[S_TAU].buf, *lo = b[S_MIN].buf, *hi = b[S_MAX].buf;
    double *ctrl = b[S_CTRL].buf, *qpos = b[S_QPOS].buf, *hold = b[S_HOLD].buf;
    long status = 0;
    for (Py_ssize_t i = 0; i < nu; i++)
        if (!isfinite(tau[i])) status = 1;
    if (status == 0) {
        for (Py_ssize_t i = 0; i < nu; i++) {
            double t = tau[i] > lo[i] ? tau[i] : lo[i];   /* np.maximum then np.minimum */
            ctrl[i] = t < hi[i] ? t : hi[i];
        }
        Py_BEGIN_ALLOW_THREADS
        ((mj_md_fn)p[0])(p[1], p[2]);
        Py_END_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < nq; i++)
            if (!isfinite(qpos[i])) status = 2;
        if (status == 0) memcpy(hold, qpos, (size_t)nq * sizeof(double));
    }
    release(b, S_N);
    return PyLong_FromLong(status);
}

static const char *FT_NAMES[] = {"reading", "rotation", "gravity_map", "weight", "filter_matrix", "filter_state",
                                 "wrench"};
enum { F_READ, F_ROT, F_W, F_WEIGHT, F_M, F_S, F_OUT, F_N };

static PyObject *ft_update(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != F_N) {
        PyErr_Format(PyExc_TypeError, "ft_update() takes %d arguments (%zd given)", F_N, nargs);
        return NULL;
    }
    Py_buffer b[F_N];
    if (get_buffers("ft_update", FT_NAMES, args, F_N, b, (1u << F_S) | (1u << F_OUT)) < 0) return NULL;
    const Py_ssize_t want[F_N] = {6, 9, 18, 3, 9, 18, 6};
    if (check_len("ft_update", FT_NAMES, b, want, F_N) < 0) {
        release(b, F_N);
        return NULL;
    }
    const double *reading = b[F_READ].buf, *r = b[F_ROT].buf, *w = b[F_W].buf, *weight = b[F_WEIGHT].buf,
                 *m = b[F_M].buf;
    double *s = b[F_S].buf, *out = b[F_OUT].buf;
    double f[3], x[6];
    for (int j = 0; j < 3; j++)        /* R^T weight: the weight in the sensor frame */
        f[j] = weight[0] * r[j] + weight[1] * r[3 + j] + weight[2] * r[6 + j];
    for (int i = 0; i < 6; i++)        /* contact = -reading - W f */
        x[i] = -reading[i] - (w[3 * i] * f[0] + w[3 * i + 1] * f[1] + w[3 * i + 2] * f[2]);
    for (int c = 0; c < 6; c++) {      /* one step of the transposed direct form II, per channel */
        double z0 = s[6 + c], z1 = s[12 + c];
        double y = m[0] * x[c] + m[1] * z0 + m[2] * z1;
        double n0 = m[3] * x[c] + m[4] * z0 + m[5] * z1;
        double n1 = m[6] * x[c] + m[7] * z0 + m[8] * z1;
        s[c] = x[c];
        s[6 + c] = n0;
        s[12 + c] = n1;
        out[c] = y;
    }
    release(b, F_N);
    Py_RETURN_NONE;
}

static const char *ARM_NAMES[] = {"q", "qpos", "site_xpos", "site_xmat", "position", "rotation", "jacobian",
                                  "gravity", "inertia_q"};
enum { A_Q, A_QPOS, A_XPOS, A_XMAT, A_POS, A_ROT, A_JAC, A_G, A_LQ, A_N };

static PyObject *arm_state(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    /* mj_kinematics, mj_comPos, mj_jacSite, mj_rne, model, data, 9 arrays, site, tolerance^2 */
    if (nargs != 6 + A_N + 2) {
        PyErr_Format(PyExc_TypeError, "arm_state() takes %d arguments (%zd given)", 6 + A_N + 2, nargs);
        return NULL;
    }
    void *p[6];
    if (get_pointers(args, 6, p) < 0) return NULL;
    int site = (int)PyLong_AsLong(args[6 + A_N]);
    if (site == -1 && PyErr_Occurred()) return NULL;
    double tolerance_sq = PyFloat_AsDouble(args[6 + A_N + 1]);
    if (tolerance_sq == -1.0 && PyErr_Occurred()) return NULL;
    Py_buffer b[A_N];
    if (get_buffers("arm_state", ARM_NAMES, args + 6, A_N, b,
                    (1u << A_QPOS) | (1u << A_POS) | (1u << A_ROT) | (1u << A_JAC) | (1u << A_G)) < 0)
        return NULL;
    Py_ssize_t nq = b[A_QPOS].len / 8, nv = b[A_G].len / 8;
    const Py_ssize_t want[A_N] = {nq, nq, b[A_XPOS].len / 8, b[A_XMAT].len / 8, 3, 9, 6 * nv, nv, nq};
    if (check_len("arm_state", ARM_NAMES, b, want, A_N) < 0 || site < 0 || 3 * (Py_ssize_t)site + 3 > want[A_XPOS]
        || 9 * (Py_ssize_t)site + 9 > want[A_XMAT]) {
        if (!PyErr_Occurred()) PyErr_Format(PyExc_ValueError, "arm_state(): site %d out of range", site);
        release(b, A_N);
        return NULL;
    }
    const void *m = p[4];
    void *d = p[5];
    double *jac = b[A_JAC].buf;
    memcpy(b[A_QPOS].buf, b[A_Q].buf, (size_t)nq * sizeof(double));
    ((mj_md_fn)p[0])(m, d);
    ((mj_md_fn)p[1])(m, d);
    ((mj_jacsite_fn)p[2])(m, d, jac, jac + 3 * nv, site);
    ((mj_rne_fn)p[3])(m, d, 0, b[A_G].buf);
    memcpy(b[A_POS].buf, (const double *)b[A_XPOS].buf + 3 * site, 3 * sizeof(double));
    memcpy(b[A_ROT].buf, (const double *)b[A_XMAT].buf + 9 * site, 9 * sizeof(double));
    const double *q = b[A_Q].buf, *lq = b[A_LQ].buf;
    double moved = 0.0;
    for (Py_ssize_t i = 0; i < nq; i++) moved += (q[i] - lq[i]) * (q[i] - lq[i]);
    release(b, A_N);
    return PyBool_FromLong(moved > tolerance_sq);
}

static PyMethodDef METHODS[] = {
    {"physics_step", (PyCFunction)(void (*)(void))physics_step, METH_FASTCALL,
     "physics_step(mj_step, model, data, tau, torque_min, torque_max, ctrl, qpos, hold_q) -> status "
     "(0 stepped, 1 tau not finite, 2 state NaN)."},
    {"ft_update", (PyCFunction)(void (*)(void))ft_update, METH_FASTCALL,
     "ft_update(reading, rotation, gravity_map, weight, filter_matrix, filter_state, wrench): the F/T chain."},
    {"arm_state", (PyCFunction)(void (*)(void))arm_state, METH_FASTCALL,
     "arm_state(mj_kinematics, mj_comPos, mj_jacSite, mj_rne, model, data, q, qpos, site_xpos, site_xmat, "
     "position, rotation, jacobian, gravity, inertia_q, site, tolerance_sq) -> bool: kinematics, Jacobian "
     "and g(q) at q; True when q moved more than the tolerance from inertia_q."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef MODULE = {PyModuleDef_HEAD_INIT, "_cycle",
                                    "The simulated cell's 1 kHz MuJoCo calls in C (see primlafd_ros.sim.compiled_cycle).",
                                    -1, METHODS};

PyMODINIT_FUNC PyInit__cycle(void) { return PyModule_Create(&MODULE); }
