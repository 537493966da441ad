/*
 * drake-fxt compiled hot path: the paper controller's signal chain in one pass.
 *
 * This file is a second, fused form of the equations in drake_fxt/math (the
 * reference form).  Each block below names the Python function it mirrors;
 * tests/test_compiled.py checks that both forms agree to 1e-12 on random inputs.
 * Shared subexpressions (sigma, r = z1/sigma, |S1|, h S2, the RBF sums, ...) are
 * computed once per call and no memory is allocated.
 *
 * Parameter vector layout (built by drake_fxt.compiled.pack_params, checked there):
 *   p[0] = n, p[1] = number of RBF centres c, then
 *   NVEC per-joint blocks of n values (see the P_* offsets), then the scalars
 *   (see the S_* offsets), then the c centres.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

#define MAX_JOINTS 32

/* per-joint vectors, in this order */
enum {
    V_M0, V_H1, V_H2, V_LAMBDA1, V_LAMBDA2, V_K1, V_K2, V_k1, V_k2,
    V_SIGMA0, V_SIGMA_INF, V_VARPI, V_ETA,
    V_QD_OFFSET, V_QD_COS, V_QD_SIN, V_QD_FREQ, NVEC
};
/* scalars, in this order */
enum {
    S_M1, S_N1, S_P1, S_Q1, S_M2, S_N2, S_P2, S_Q2, S_M3, S_N3, S_P3, S_Q3,
    S_MU, S_KN, S_KD, S_R1, S_R2, S_R3, S_R4, S_U, S_SIGN_WIDTH,
    S_PRESCRIBED, S_AUXILIARY, S_ADAPTATION, NSCALAR
};
/* output blocks of n values, then two scalars */
enum {
    O_V, O_S, O_Z1, O_S1, O_SIGMA, O_RBF, O_QD, O_QD_DOT, O_QD_DDOT, O_HBAR_DOT, NOUT
};

static inline double sgn(double x) { return (double)((x > 0.0) - (x < 0.0)); }

/* surface.sig: |x|^a sign(x) */
static inline double sig(double x, double a) { return pow(fabs(x), a) * sgn(x); }

/* surface.sign: exact, or tanh(x / width) */
static inline double sign_w(double x, double width) {
    return width > 0.0 ? tanh(x / width) : sgn(x);
}

typedef struct {
    int n, c;
    const double *vec[NVEC];
    const double *sc;
    const double *centres;
} Params;

static int unpack(const double *p, Py_ssize_t len, Params *P) {
    if (len < 2) return -1;
    P->n = (int)p[0];
    P->c = (int)p[1];
    if (P->n < 1 || P->n > MAX_JOINTS || P->c < 1) return -1;
    if (len != 2 + (Py_ssize_t)NVEC * P->n + NSCALAR + P->c) return -1;
    for (int k = 0; k < NVEC; ++k) P->vec[k] = p + 2 + k * P->n;
    P->sc = p + 2 + NVEC * P->n;
    P->centres = P->sc + NSCALAR;
    return 0;
}

/*
 * The chain of drake_fxt.math.control.controller_signals plus, when u != NULL,
 * the derivatives of (24), (42), (43).  x = [q; qdot] (2n), xc = [hbar; theta_hat;
 * tau_hat] (n + 2).  Returns -1, or the first joint whose S1 is not finite.
 */
static int evaluate(const Params *P, double t, const double *x, const double *xc,
                    const double *u, double *out) {
    const int n = P->n;
    const double *const *V = P->vec;
    const double *S = P->sc;
    const int pp = S[S_PRESCRIBED] != 0.0;
    const int aux = S[S_AUXILIARY] != 0.0;
    const int adapt = S[S_ADAPTATION] != 0.0;
    const double a1 = S[S_M1] / S[S_N1], b1 = S[S_P1] / S[S_Q1];
    const double a2 = S[S_M2] / S[S_N2], b2 = S[S_P2] / S[S_Q2];
    const double a3 = S[S_M3] / S[S_N3], b3 = S[S_P3] / S[S_Q3];
    const double dexp2 = (S[S_M2] - S[S_N2]) / S[S_N2];
    const double mu = S[S_MU], width = S[S_SIGN_WIDTH], U = S[S_U];
    /* surface.phi_coefficients */
    const double l1 = (2.0 - b2) * pow(mu, b2 - 1.0);
    const double l2 = (b2 - 1.0) * pow(mu, b2 - 2.0);
    const double theta = adapt ? xc[n] : 0.0;
    const double tau = adapt ? xc[n + 1] : 0.0;
    double *o[NOUT];
    for (int k = 0; k < NOUT; ++k) o[k] = out + k * n;

    /* rbf.rbf_sq_norm with Z = [q; qdot]: prod_k sum_c exp(-2 (Z_k - c)^2 / eta^2) */
    for (int i = 0; i < n; ++i) {
        const double scale = -2.0 / (V[V_ETA][i] * V[V_ETA][i]);
        double prod = 1.0;
        for (int k = 0; k < 2 * n; ++k) {
            double sum = 0.0;
            for (int j = 0; j < P->c; ++j) {
                const double d = x[k] - P->centres[j];
                sum += exp(scale * (d * d));
            }
            prod *= sum;
        }
        o[O_RBF][i] = prod;
    }

    int bad = -1;
    double ss = 0.0, s2rbf = 0.0;
    for (int i = 0; i < n; ++i) {
        const double hbar = aux ? xc[i] : 0.0;
        /* trajectory.sinusoidal_reference */
        const double w = V[V_QD_FREQ][i], ca = V[V_QD_COS][i], sa = V[V_QD_SIN][i];
        const double cw = cos(w * t), sw = sin(w * t);
        const double qd = V[V_QD_OFFSET][i] + ca * cw + sa * sw;
        const double qd_dot = w * (-ca * sw + sa * cw);
        const double qd_ddot = -w * w * (ca * cw + sa * sw);
        /* envelope.performance_function, eq. (17)/(56) */
        const double e = (V[V_SIGMA0][i] - V[V_SIGMA_INF][i]) * exp(-V[V_VARPI][i] * t);
        const double sigma = e + V[V_SIGMA_INF][i];
        const double sigma_dot = -V[V_VARPI][i] * e;
        const double sigma_ddot = V[V_VARPI][i] * V[V_VARPI][i] * e;
        const double z1 = x[i] - qd, z2 = x[n + i] - qd_dot;
        double S1, h, psi, psi_dot;
        if (pp) {
            const double k1 = V[V_k1][i], k2 = V[V_k2][i], r = z1 / sigma;
            S1 = 0.5 * log((k1 + r) / (k2 - r));                 /* (20) */
            h = (k1 + k2) / (2.0 * sigma * (k1 + r) * (k2 - r));  /* (21) */
            psi = sigma_dot / sigma;                               /* (22) */
            psi_dot = sigma_ddot / sigma - psi * psi;              /* (23) */
        } else {
            S1 = z1; h = 1.0; psi = 0.0; psi_dot = 0.0;
        }
        if (!isfinite(S1) && bad < 0) bad = i;
        const double S2 = z2 - psi * z1;
        const double aS1 = fabs(S1);
        /* surface.phi and surface.phi_derivative, eq. (30) */
        const double phi = aS1 <= mu ? l1 * S1 + l2 * S1 * aS1 : sig(S1, b2);
        const double dphi = aS1 <= mu ? l1 + 2.0 * l2 * aS1 : b2 * pow(aS1, b2 - 1.0);
        /* surface.sliding_surface, eq. (29) */
        const double s = S2 + V[V_LAMBDA1][i] * sig(S1, a2) + V[V_LAMBDA2][i] * phi - hbar;
        const double hS2 = h * S2, M0 = V[V_M0][i];
        const double sig_h1 = sig(hbar, a1), sig_h2 = sig(hbar, b1);
        /* control.control_law, eq. (41) */
        const double v =
            -V[V_K1][i] * sig(s, a3)
            - V[V_K2][i] * sig(s, b3)
            + M0 * (qd_ddot + psi_dot * z1 + psi * z2)
            - a2 * M0 * V[V_LAMBDA1][i] * pow(aS1, dexp2) * hS2
            - M0 * V[V_LAMBDA2][i] * dphi * hS2
            - M0 * V[V_H1][i] * sig_h1
            - M0 * V[V_H2][i] * sig_h2
            - U * sign_w(hbar, width)
            - 0.5 * S[S_KN] * theta * s * o[O_RBF][i]
            - tau * sign_w(s, width);
        o[O_V][i] = v; o[O_S][i] = s; o[O_Z1][i] = z1; o[O_S1][i] = S1;
        o[O_SIGMA][i] = sigma; o[O_QD][i] = qd; o[O_QD_DOT][i] = qd_dot;
        o[O_QD_DDOT][i] = qd_ddot;
        ss += s * s;
        s2rbf += s * s * o[O_RBF][i];
        if (u != NULL) {
            /* auxiliary.hbar_dot, eq. (24) */
            o[O_HBAR_DOT][i] = aux ? (-V[V_H1][i] * sig_h1 - V[V_H2][i] * sig_h2
                                      - U * sign_w(hbar, width) / M0 + (u[i] - v) / M0)
                                   : 0.0;
        }
    }
    if (u != NULL) {
        double *d = out + NOUT * n;
        if (adapt) {
            /* adaptation.theta_hat_dot (42) and tau_hat_dot (43) */
            d[0] = 0.5 * S[S_KN] * s2rbf - S[S_R1] * sig(theta, a3) - S[S_R2] * sig(theta, b3);
            d[1] = S[S_KD] * sqrt(ss) - S[S_R3] * sig(tau, a3) - S[S_R4] * sig(tau, b3);
        } else {
            d[0] = 0.0; d[1] = 0.0;
        }
    }
    return bad;
}

static int get_buffer(PyObject *obj, Py_buffer *view, int writable, Py_ssize_t want,
                      const char *name) {
    if (PyObject_GetBuffer(obj, view, (writable ? PyBUF_WRITABLE : 0) | PyBUF_C_CONTIGUOUS
                           | PyBUF_FORMAT) < 0)
        return -1;
    if (view->itemsize != sizeof(double) || view->format == NULL || strcmp(view->format, "d")) {
        PyErr_Format(PyExc_TypeError, "%s: expected a contiguous float64 array", name);
        PyBuffer_Release(view);
        return -1;
    }
    if (want >= 0 && view->len != want * (Py_ssize_t)sizeof(double)) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd values, got %zd", name, want,
                     view->len / (Py_ssize_t)sizeof(double));
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* evaluate(params, t, x, xc, u_or_None, out) -> int */
static PyObject *py_evaluate(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "evaluate(params, t, x, xc, u, out) takes 6 arguments");
        return NULL;
    }
    Py_buffer bp, bx, bxc, bu, bo;
    Params P;
    const double t = PyFloat_AsDouble(args[1]);
    if (t == -1.0 && PyErr_Occurred()) return NULL;
    if (get_buffer(args[0], &bp, 0, -1, "params") < 0) return NULL;
    if (unpack((const double *)bp.buf, bp.len / (Py_ssize_t)sizeof(double), &P) < 0) {
        PyBuffer_Release(&bp);
        PyErr_SetString(PyExc_ValueError, "params: not a vector made by pack_params");
        return NULL;
    }
    const int n = P.n;
    int has_u = args[4] != Py_None, ok = 0, bad = -1;
    if (get_buffer(args[2], &bx, 0, 2 * n, "x") == 0) {
        if (get_buffer(args[3], &bxc, 0, n + 2, "xc") == 0) {
            if (!has_u || get_buffer(args[4], &bu, 0, n, "u") == 0) {
                if (get_buffer(args[5], &bo, 1, NOUT * n + 2, "out") == 0) {
                    bad = evaluate(&P, t, (const double *)bx.buf, (const double *)bxc.buf,
                                   has_u ? (const double *)bu.buf : NULL, (double *)bo.buf);
                    ok = 1;
                    PyBuffer_Release(&bo);
                }
                if (has_u) PyBuffer_Release(&bu);
            }
            PyBuffer_Release(&bxc);
        }
        PyBuffer_Release(&bx);
    }
    PyBuffer_Release(&bp);
    if (!ok) return NULL;
    return PyLong_FromLong(bad);
}

static PyMethodDef methods[] = {
    {"evaluate", (PyCFunction)(void (*)(void))py_evaluate, METH_FASTCALL,
     "evaluate(params, t, x, xc, u, out) -> int\n\n"
     "The fused chain (17)-(41) and, if u is not None, the derivatives (24), (42), (43).\n"
     "Writes out (10 n + 2 values) and returns -1, or the first joint whose S1 of (20)\n"
     "is not finite (the state is outside the envelope (16))."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_fxt",
                                    "Compiled hot path of drake-fxt (see drake_fxt.compiled).",
                                    -1, methods};

PyMODINIT_FUNC PyInit__fxt(void) {
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) return NULL;
    PyModule_AddIntConstant(m, "NVEC", NVEC);
    PyModule_AddIntConstant(m, "NSCALAR", NSCALAR);
    PyModule_AddIntConstant(m, "NOUT", NOUT);
    PyModule_AddIntConstant(m, "MAX_JOINTS", MAX_JOINTS);
    return m;
}
