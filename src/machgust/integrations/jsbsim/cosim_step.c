/* The per-step exchange of machgust.integrations.jsbsim.cosim's JSBSim loop as a CPython extension (_cosim_step).
 *
 * One call per JSBSim step: JSBSim's raw rigid-body signals in (q, θ, α, α̇ as read from its property
 * nodes), the block inputs formed (ḧ, q̇ solved implicitly from the block's own rigid-mode lift and
 * moment), recorded and stepped, the outputs recorded, and the external-reaction magnitudes (lift
 * [lbf], moment [lbf ft]) returned. It repeats exactly the arithmetic of machgust.cosim._Exchange
 * and of mg_step in lti.c for the block (same operations in the same order; no FMA contraction, see
 * the build flags), so the Python loop with the ctypes stepper and this one give the same bits. A
 * METH_FASTCALL call costs ~0.1 µs where a ctypes call of mg_step costs ~1 µs.
 *
 * new(dims, addresses, constants) -> capsule: dims = (nx, nz, no, ny, nh, n, je) with no = 5 + the
 * command inputs and je the elevator command's index among them (-1: none); addresses of the
 * float64/int64 buffers the caller keeps alive (at, bt, ct, dtr: A, B, C, D transposed; their plan
 * idx and val arrays, A B C D order, see `plan`; i0, f, hist, x, y, u, work, w, gdown, uin, yout,
 * elev); constants = (th0, a0, u_inf, ft, qs, qsc, c2u, cl_alpha, cl_q, cl_alphadot, cm_alpha, cm_q,
 * cm_alphadot, lbf, lbf_ft, k00, k01, k10, k11, de0, cl_de, cm_de), k = K^-1 of the implicit solve.
 * step(capsule, q, theta, alpha, alphadot, elevator) -> (lift_lbf, moment_lbfft).
 * run(dims, addresses) -> None: the block alone on recorded inputs (replay).
 * count(capsule) -> steps taken. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <string.h>

/* A matrix stored transposed (mt[j * rows + i] = M[i][j]) with its column plan: idx = [kind (cols) |
 * ptr (cols + 1) | row (nnz)], kind[j] = 1 for a dense column, 0 for a sparse one whose nonzeros are
 * val[ptr[j] .. ptr[j+1]) at rows row[...]. Skipping exact zeros changes no bit: each sum starts at
 * +0.0 and so is never -0.0, and out + (±0) = out for finite inputs. */
typedef struct {
    long rows, cols;
    const double *mt, *val;
    const long *kind, *ptr, *row;
} plan;

typedef struct {
    long nx, nz, no, ny, nh, n, i, je;
    plan pa, pb, pc, pd;
    const double *f, *w, *gdown;
    const long *i0;
    double *hist, *x, *y, *u, *work, *uin, *yout, *elev;
    double th0, a0, u_inf, ft, qs, qsc, c2u;
    double cla, clq, clad, cma, cmq, cmad, lbf, lbf_ft, k00, k01, k10, k11, g_prev, de0, cl_de, cm_de;
} state;

/* out[i] += sum_j M[i][j] v[j], j in order (as acc_mv), four dense columns per pass, sparse columns
 * by their nonzeros: per element the same additions in the same order, so the same bits. */
static inline void acc_plan(const plan *m, const double *restrict v, double *restrict out)
{
    const long rows = m->rows, cols = m->cols;
    long j = 0;
    while (j < cols) {
        if (!m->kind[j]) {
            const double vj = v[j];
            for (long k = m->ptr[j]; k < m->ptr[j + 1]; ++k) out[m->row[k]] += m->val[k] * vj;
            ++j;
            continue;
        }
        long j1 = j;
        while (j1 < cols && m->kind[j1]) ++j1;
        for (; j + 4 <= j1; j += 4) {
            const double *c0 = m->mt + j * rows, *c1 = c0 + rows, *c2 = c1 + rows, *c3 = c2 + rows;
            const double v0 = v[j], v1 = v[j + 1], v2 = v[j + 2], v3 = v[j + 3];
            for (long i = 0; i < rows; ++i) out[i] = (((out[i] + c0[i] * v0) + c1[i] * v1) + c2[i] * v2) + c3[i] * v3;
        }
        for (; j < j1; ++j) {
            const double *c0 = m->mt + j * rows, v0 = v[j];
            for (long i = 0; i < rows; ++i) out[i] += c0[i] * v0;
        }
    }
}

/* The gust w enters the delay line, the zone gusts into u[0..nz) (as mg_step of lti.c). */
static void zones_in(state *s, double w)
{
    const long nh = s->nh;
    double *hist = s->hist;
    memmove(hist, hist + 1, (size_t)(nh - 1) * sizeof(double));
    hist[nh - 1] = w;
    for (long z = 0; z < s->nz; ++z) s->u[z] = (1.0 - s->f[z]) * hist[s->i0[z]] + s->f[z] * hist[s->i0[z] - 1];
}

/* Output k of C x + D u, summed as acc_plan sums it (columns in order from +0.0; the plan's skipped
 * zeros change no bit). */
static double out_row(const state *s, long k)
{
    const long nx = s->nx, nu = s->nz + s->no, ny = s->ny;
    const double *ct = s->pc.mt, *dtr = s->pd.mt;
    double acc = 0.0;
    for (long j = 0; j < nx; ++j) acc += ct[j * ny + k] * s->x[j];
    for (long j = 0; j < nu; ++j) acc += dtr[j * ny + k] * s->u[j];
    return acc;
}

/* y = C x + D u, x <- A x + B u (the arithmetic of mg_step of lti.c), u complete. */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
__attribute__((target_clones("avx2", "default")))
#endif
static void block_step(state *s)
{
    const long nx = s->nx, ny = s->ny;
    double *u = s->u, *y = s->y, *work = s->work;
    for (long i = 0; i < ny; ++i) y[i] = 0.0;
    acc_plan(&s->pc, s->x, y);
    acc_plan(&s->pd, u, y);
    for (long i = 0; i < nx; ++i) work[i] = 0.0;
    acc_plan(&s->pa, s->x, work);
    acc_plan(&s->pb, u, work);
    memcpy(s->x, work, (size_t)nx * sizeof(double));
}

static void destroy(PyObject *cap)
{
    PyMem_Free(PyCapsule_GetPointer(cap, "machgust.cosim_step"));
}

static int as_doubles(PyObject *seq, double *out, Py_ssize_t n, const char *what)
{
    PyObject *fast = PySequence_Fast(seq, what);
    if (!fast) return -1;
    if (PySequence_Fast_GET_SIZE(fast) != n) {
        Py_DECREF(fast);
        PyErr_Format(PyExc_ValueError, "%s: expected %zd values", what, n);
        return -1;
    }
    for (Py_ssize_t k = 0; k < n; ++k) out[k] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(fast, k));
    Py_DECREF(fast);
    return PyErr_Occurred() ? -1 : 0;
}

/* The 4 plans from addresses p[0..3] (A, B, C, D transposed), p[k+4] (their idx), p[k+8] (their val). */
static void set_plans(state *s, void **p)
{
    plan *pl[4] = {&s->pa, &s->pb, &s->pc, &s->pd};
    const long rows[4] = {s->nx, s->nx, s->ny, s->ny}, nu = s->nz + s->no;
    const long cols[4] = {s->nx, nu, s->nx, nu};
    for (int k = 0; k < 4; ++k) {
        const long *idx = p[k + 4];
        pl[k]->rows = rows[k];
        pl[k]->cols = cols[k];
        pl[k]->mt = p[k];
        pl[k]->kind = idx;
        pl[k]->ptr = idx + cols[k];
        pl[k]->row = idx + 2 * cols[k] + 1;
        pl[k]->val = p[k + 8];
    }
}

static PyObject *new_state(PyObject *self, PyObject *args)
{
    PyObject *dims, *addr, *consts;
    if (!PyArg_ParseTuple(args, "OOO", &dims, &addr, &consts)) return NULL;
    double d[7], c[22];
    void *p[24];
    if (as_doubles(dims, d, 7, "dims") < 0 || as_doubles(consts, c, 22, "constants") < 0) return NULL;
    PyObject *fast = PySequence_Fast(addr, "addresses");
    if (!fast) return NULL;
    if (PySequence_Fast_GET_SIZE(fast) != 24) {
        Py_DECREF(fast);
        PyErr_SetString(PyExc_ValueError, "addresses: expected 24");
        return NULL;
    }
    for (int k = 0; k < 24; ++k) p[k] = PyLong_AsVoidPtr(PySequence_Fast_GET_ITEM(fast, k));
    Py_DECREF(fast);
    if (PyErr_Occurred()) return NULL;
    state *s = PyMem_Calloc(1, sizeof(state));
    if (!s) return PyErr_NoMemory();
    s->nx = (long)d[0]; s->nz = (long)d[1]; s->no = (long)d[2]; s->ny = (long)d[3]; s->nh = (long)d[4];
    s->n = (long)d[5]; s->je = (long)d[6];
    set_plans(s, p);
    s->i0 = p[12]; s->f = p[13]; s->hist = p[14]; s->x = p[15]; s->y = p[16]; s->u = p[17]; s->work = p[18];
    s->w = p[19]; s->gdown = p[20]; s->uin = p[21]; s->yout = p[22]; s->elev = p[23];
    s->th0 = c[0]; s->a0 = c[1]; s->u_inf = c[2]; s->ft = c[3]; s->qs = c[4]; s->qsc = c[5]; s->c2u = c[6];
    s->cla = c[7]; s->clq = c[8]; s->clad = c[9]; s->cma = c[10]; s->cmq = c[11]; s->cmad = c[12];
    s->lbf = c[13]; s->lbf_ft = c[14]; s->k00 = c[15]; s->k01 = c[16]; s->k10 = c[17]; s->k11 = c[18];
    s->de0 = c[19]; s->cl_de = c[20]; s->cm_de = c[21];
    s->g_prev = 0.0;
    if (s->no < 5 || s->je < -1 || s->je >= s->no - 5) {
        PyMem_Free(s);
        PyErr_SetString(PyExc_ValueError, "the co-simulation block takes 5 inputs and its commands besides the gust");
        return NULL;
    }
    PyObject *cap = PyCapsule_New(s, "machgust.cosim_step", destroy);
    if (!cap) PyMem_Free(s);
    return cap;
}

static PyObject *step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "step(state, q, theta, alpha, alphadot, elevator)");
        return NULL;
    }
    state *s = PyCapsule_GetPointer(args[0], "machgust.cosim_step");
    if (!s) return NULL;
    double v[5];
    for (int k = 0; k < 5; ++k) v[k] = PyFloat_AsDouble(args[k + 1]);
    if (PyErr_Occurred()) return NULL;
    if (s->i >= s->n) {
        PyErr_SetString(PyExc_IndexError, "step: the record is full");
        return NULL;
    }
    const double qv = v[0], theta = v[1], alpha = v[2], ad = v[3], de = v[4] - s->de0;
    const long i = s->i, nz = s->nz, nc = s->no - 5;
    /* As machgust.cosim._Exchange, operation by operation. */
    const double dth = theta - s->th0;
    const double alpha_rb = (alpha - s->a0) + s->g_prev * s->ft / s->u_inf;
    const double hd = s->u_inf * (dth - alpha_rb);
    double *in = s->uin + i * (1 + s->no), *u = s->u;
    in[0] = s->w[i];
    zones_in(s, in[0]);
    u[nz] = dth; u[nz + 1] = hd; u[nz + 2] = qv; u[nz + 3] = 0.0; u[nz + 4] = 0.0;
    for (long j = 0; j < nc; ++j) u[nz + 5 + j] = 0.0;
    if (s->je >= 0) u[nz + 5 + s->je] = de;
    const double r0 = out_row(s, 0), r1 = out_row(s, 1);  /* lift, moment with ḧ = q̇ = 0 */
    const double hdd = s->k00 * r0 + s->k01 * r1, qdot = s->k10 * r0 + s->k11 * r1;
    u[nz + 3] = hdd; u[nz + 4] = qdot;
    in[1] = dth; in[2] = hd; in[3] = qv; in[4] = hdd; in[5] = qdot;
    for (long j = 0; j < nc; ++j) in[6 + j] = u[nz + 5 + j];
    s->elev[i] = de;
    block_step(s);
    memcpy(s->yout + i * s->ny, s->y, (size_t)s->ny * sizeof(double));
    const double dal = alpha - s->a0;
    const double l_qs = s->qs * (s->cla * dal + (s->clq * qv + s->clad * ad) * s->c2u + s->cl_de * de);
    const double m_qs = s->qsc * (s->cma * dal + (s->cmq * qv + s->cmad * ad) * s->c2u + s->cm_de * de);
    s->g_prev = s->gdown[i];
    s->i = i + 1;
    return Py_BuildValue("(dd)", (s->y[0] - l_qs) / s->lbf, (s->y[1] - m_qs) / s->lbf_ft);
}

static PyObject *count(PyObject *self, PyObject *cap)
{
    state *s = PyCapsule_GetPointer(cap, "machgust.cosim_step");
    return s ? PyLong_FromLong(s->i) : NULL;
}

/* run(dims, addresses): the block alone on recorded inputs, from rest (replay of a cosim log):
 * dims = (nx, nz, no, ny, nh, n); addresses as new()'s up to f, then uin (n x (1 + no)), yout (n x ny). */
static PyObject *run_block(PyObject *self, PyObject *args)
{
    PyObject *dims, *addr;
    if (!PyArg_ParseTuple(args, "OO", &dims, &addr)) return NULL;
    double d[6];
    void *p[16];
    if (as_doubles(dims, d, 6, "dims") < 0) return NULL;
    PyObject *fast = PySequence_Fast(addr, "addresses");
    if (!fast) return NULL;
    if (PySequence_Fast_GET_SIZE(fast) != 16) {
        Py_DECREF(fast);
        PyErr_SetString(PyExc_ValueError, "addresses: expected 16");
        return NULL;
    }
    for (int k = 0; k < 16; ++k) p[k] = PyLong_AsVoidPtr(PySequence_Fast_GET_ITEM(fast, k));
    Py_DECREF(fast);
    if (PyErr_Occurred()) return NULL;
    state s = {0};
    s.nx = (long)d[0]; s.nz = (long)d[1]; s.no = (long)d[2]; s.ny = (long)d[3]; s.nh = (long)d[4];
    s.n = (long)d[5];
    set_plans(&s, p);
    s.i0 = p[12]; s.f = p[13];
    const double *uin = p[14];
    double *yout = p[15];
    double *buf = PyMem_Calloc((size_t)(s.nh + 2 * s.nx + s.ny + s.nz + s.no), sizeof(double));
    if (!buf) return PyErr_NoMemory();
    s.hist = buf; s.x = s.hist + s.nh; s.work = s.x + s.nx; s.y = s.work + s.nx; s.u = s.y + s.ny;
    for (long i = 0; i < s.n; ++i) {
        const double *in = uin + i * (1 + s.no);
        zones_in(&s, in[0]);
        memcpy(s.u + s.nz, in + 1, (size_t)s.no * sizeof(double));
        block_step(&s);
        memcpy(yout + i * s.ny, s.y, (size_t)s.ny * sizeof(double));
    }
    PyMem_Free(buf);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"run", run_block, METH_VARARGS, "run(dims, addresses): the block alone on recorded inputs"},
    {"new", new_state, METH_VARARGS, "new(dims, addresses, constants) -> state"},
    {"step", (PyCFunction)(void (*)(void))step, METH_FASTCALL, "step(state, q, θ, α, α̇, δe) -> (lift, moment)"},
    {"count", count, METH_O, "count(state) -> steps taken"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_cosim_step", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__cosim_step(void) { return PyModule_Create(&module); }
