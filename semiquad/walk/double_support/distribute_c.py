"""The C source of the double support's force distribution and RK4 step (compiled by :mod:`~.kernel`).

* ``sq_ds_distribute``: M, h, J, dJ dX from the model's compiled ``sq_step_terms``; Householder QR
  of J^T (Z, the minimum-norm ddX_p) and of J_b (n, the minimum-norm F_0); a_c nearest ddX_c in the
  M metric; the max-min internal force (the same candidates, in the same order as
  :func:`semiquad.walk.double_support.force_distribution.maxmin_lines`). It leaves the QP data (W, x_c, C, d) of the
  cone rows in ``qp`` and the unlimited (a_c, z) in the workspace, for the QP
  (:func:`~semiquad.walk.double_support.force_distribution.cone_qp`, in Python) and the torque-limited branch
  (:mod:`semiquad.walk.double_support.command_c`); ``sq_ds_finish`` forms u, F and ddX from (a, z);
  ``sq_ds_margins``: the cone margins of many states, never relaxed (:mod:`semiquad.walk.double_support.lead_in`);
* ``sq_ds_rk4``: one classical RK4 step of the plant with both feet held under a held torque,
  through the model's compiled ``sq_contact_solve``, and the first stage's reactions.

Units: forces [N], torques [N m], accelerations [rad/s^2, m/s^2], dt [s].
"""

from __future__ import annotations

from semiquad.model.compiled import DENSE_SOLVE_C

DISTRIBUTE_C = r"""
#include <math.h>
typedef void (*terms_fn)(const double *, const double *, const double *, double *);
typedef int (*solve_fn)(const double *, const double *, const double *, const double *, int, double *);

/* Householder QR of A (m x k, row-major, m <= 7, k < m): Q (m x m, row-major) orthogonal and R (k x k
   upper) with A = Q[:, :k] R. Returns 1 if a column vanishes. */
static int qr(int m, int k, const double *A_in, double *Q, double *R) {
  double A[49], V[7][7];
  for (int i = 0; i < m * k; ++i) A[i] = A_in[i];
  for (int j = 0; j < k; ++j) {
    double nrm = 0.0;
    for (int i = j; i < m; ++i) nrm += A[i * k + j] * A[i * k + j];
    nrm = sqrt(nrm);
    if (!(nrm > 1e-300)) return 1;
    double alpha = A[j * k + j] > 0 ? -nrm : nrm;
    double vn = 0.0;
    for (int i = 0; i < m; ++i) V[j][i] = 0.0;
    for (int i = j; i < m; ++i) V[j][i] = A[i * k + j] - (i == j ? alpha : 0.0);
    for (int i = j; i < m; ++i) vn += V[j][i] * V[j][i];
    vn = sqrt(vn);
    for (int i = j; i < m; ++i) V[j][i] /= vn;
    for (int c = j; c < k; ++c) {
      double s = 0.0;
      for (int i = j; i < m; ++i) s += V[j][i] * A[i * k + c];
      for (int i = j; i < m; ++i) A[i * k + c] -= 2.0 * s * V[j][i];
    }
  }
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j) R[i * k + j] = j >= i ? A[i * k + j] : 0.0;
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < m; ++j) Q[i * m + j] = i == j ? 1.0 : 0.0;
  for (int j = k - 1; j >= 0; --j) /* Q = H_0 ... H_{k-1} I */
    for (int c = 0; c < m; ++c) {
      double s = 0.0;
      for (int i = j; i < m; ++i) s += V[j][i] * Q[i * m + c];
      for (int i = j; i < m; ++i) Q[i * m + c] -= 2.0 * s * V[j][i];
    }
  return 0;
}

/* R^T x = b for R (k x k upper), b (k x c) row-major, in place. */
static void solve_rt(int k, int c, const double *R, double *b) {
  for (int col = 0; col < c; ++col)
    for (int i = 0; i < k; ++i) {
      double s = b[i * c + col];
      for (int j = 0; j < i; ++j) s -= R[j * k + i] * b[j * c + col];
      b[i * c + col] = s / R[i * k + i];
    }
}

""" + DENSE_SOLVE_C + r"""

/* Workspace layout (W_SIZE = 101 doubles): Z 21, ddXp 7, MZ 21, w_p 7, Gf 16, nvec 4, Ja 16
   (Ja[r][c] = J[r][3 + c]), mu 1, the unlimited a_c 3 and z 1, the cone lines' values c at a_c 4.
   QP data (QP_SIZE = 80 doubles): W 16 (4 x 4), xc 4, C (up to 12 rows x 4), d (up to 12). */
#define W_Z 0
#define W_DDXP 21
#define W_MZ 28
#define W_WP 49
#define W_GF 56
#define W_N 72
#define W_JA 76
#define W_MU 92
#define W_AC 93
#define W_ZU 96
#define W_C 97
#define QP_XC 16
#define QP_C 20
#define QP_D 68

/* out: u 4, F 4, ddX 7, margins 2 (17). */
void sq_ds_finish(const double *w, const double *a, double z, double *out) {
  double wv[7], F[4];
  for (int i = 0; i < 7; ++i) {
    double s = w[W_WP + i];
    for (int j = 0; j < 3; ++j) s += w[W_MZ + 3 * i + j] * a[j];
    wv[i] = s;
  }
  for (int r = 0; r < 4; ++r) {
    double s = w[W_GF + 4 * r + 3];
    for (int j = 0; j < 3; ++j) s += w[W_GF + 4 * r + j] * a[j];
    F[r] = s + w[W_N + r] * z;
  }
  for (int c = 0; c < 4; ++c) {
    double s = wv[3 + c];
    for (int r = 0; r < 4; ++r) s -= w[W_JA + 4 * r + c] * F[r];
    out[c] = s;
  }
  for (int r = 0; r < 4; ++r) out[4 + r] = F[r];
  for (int i = 0; i < 7; ++i) {
    double s = w[W_DDXP + i];
    for (int j = 0; j < 3; ++j) s += w[W_Z + 3 * i + j] * a[j];
    out[8 + i] = s;
  }
  const double mu = w[W_MU];
  out[15] = mu * F[1] - fabs(F[0]);
  out[16] = mu * F[3] - fabs(F[2]);
}

/* The distribution up to the QP (see the module doc). Returns 0 when the cone margin is met (out
   holds the command, as sq_ds_finish), 1 when the QP must run; qp holds the QP data of the 4 cone rows
   either way (W, xc, C rows 0-3, d 0-3). -1 if a factorization failed. t: the model's step_terms
   buffer (offsets om, oh, oj, ojd). */
int sq_ds_distribute(terms_fn terms, const double *X, const double *dX, const double *ddXc,
                     const double *p, double mu, double margin, int om, int oh, int oj, int ojd,
                     double *t, double *w, double *qp, double *out) {
  terms(X, dX, p, t);
  const double *M = t + om, *h = t + oh, *J = t + oj, *Jd = t + ojd;
  double JT[28], Q[49], R[16], y[4], ddXp[7], H[9], rhs3[3], a_c[3];
  for (int i = 0; i < 7; ++i)
    for (int r = 0; r < 4; ++r) JT[i * 4 + r] = J[r * 7 + i];
  if (qr(7, 4, JT, Q, R)) return -1;
  for (int r = 0; r < 4; ++r) y[r] = Jd[r];
  solve_rt(4, 1, R, y);
  for (int i = 0; i < 7; ++i) {
    double s = 0.0;
    for (int r = 0; r < 4; ++r) s += Q[i * 7 + r] * y[r];
    ddXp[i] = -s;
    w[W_DDXP + i] = ddXp[i];
    for (int j = 0; j < 3; ++j) w[W_Z + 3 * i + j] = Q[i * 7 + 4 + j];
  }
  const double *Z = w + W_Z;
  double *MZ = w + W_MZ;
  for (int i = 0; i < 7; ++i)
    for (int j = 0; j < 3; ++j) {
      double s = 0.0;
      for (int l = 0; l < 7; ++l) s += M[i * 7 + l] * Z[3 * l + j];
      MZ[3 * i + j] = s;
    }
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      double s = 0.0;
      for (int l = 0; l < 7; ++l) s += Z[3 * l + i] * MZ[3 * l + j];
      H[3 * i + j] = s;
    }
    double s = 0.0;
    for (int l = 0; l < 7; ++l) s += MZ[3 * l + i] * (ddXc[l] - ddXp[l]);
    rhs3[i] = s;
  }
  double Hc[9];
  for (int i = 0; i < 9; ++i) Hc[i] = H[i];
  for (int i = 0; i < 3; ++i) a_c[i] = rhs3[i];
  if (sq_dense_solve(3, Hc, a_c)) return -1;
  double Jb[12], Qb[16], Rb[9];
  for (int r = 0; r < 4; ++r)
    for (int j = 0; j < 3; ++j) Jb[3 * r + j] = J[r * 7 + j];
  if (qr(4, 3, Jb, Qb, Rb)) return -1;
  for (int r = 0; r < 4; ++r) {
    w[W_N + r] = Qb[4 * r + 3];
    for (int c = 0; c < 4; ++c) w[W_JA + 4 * r + c] = J[r * 7 + 3 + c];
  }
  for (int i = 0; i < 7; ++i) {
    double s = h[i];
    for (int l = 0; l < 7; ++l) s += M[i * 7 + l] * ddXp[l];
    w[W_WP + i] = s;
  }
  double T[12];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) T[4 * i + j] = MZ[3 * i + j];
    T[4 * i + 3] = w[W_WP + i];
  }
  solve_rt(3, 4, Rb, T);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) {
      double s = 0.0;
      for (int i = 0; i < 3; ++i) s += Qb[4 * r + i] * T[4 * i + c];
      w[W_GF + 4 * r + c] = s;
    }
  w[W_MU] = mu;
  /* cone rows: mu Fy_h - Fx_h, mu Fy_h + Fx_h, mu Fy_f - Fx_f, mu Fy_f + Fx_f */
  const double rows[16] = {-1, mu, 0, 0, 1, mu, 0, 0, 0, 0, -1, mu, 0, 0, 1, mu};
  double RG[16], Rn[4], c[4];
  for (int r = 0; r < 4; ++r) {
    for (int col = 0; col < 4; ++col) {
      double s = 0.0;
      for (int l = 0; l < 4; ++l) s += rows[4 * r + l] * w[W_GF + 4 * l + col];
      RG[4 * r + col] = s;
    }
    double s = 0.0;
    for (int l = 0; l < 4; ++l) s += rows[4 * r + l] * w[W_N + l];
    Rn[r] = s;
    c[r] = RG[4 * r] * a_c[0] + RG[4 * r + 1] * a_c[1] + RG[4 * r + 2] * a_c[2] + RG[4 * r + 3];
  }
  /* the max-min of the four lines c + Rn z: candidates 0 and the pairwise crossings, first best kept */
  double cands[7];
  int nc = 0;
  cands[nc++] = 0.0;
  for (int i = 0; i < 4; ++i)
    for (int j = i + 1; j < 4; ++j) {
      double den = Rn[i] - Rn[j];
      if (fabs(den) > 1e-12) cands[nc++] = (c[j] - c[i]) / den;
    }
  double best = -INFINITY, z = 0.0;
  for (int q = 0; q < nc; ++q) {
    double v = INFINITY;
    for (int i = 0; i < 4; ++i) { double e = c[i] + Rn[i] * cands[q]; if (e < v) v = e; }
    if (v > best) { best = v; z = cands[q]; }
  }
  /* the QP data of the cone rows (x = [a, z], C x >= d), and the unlimited (a_c, z) and lines c */
  double tr = H[0] + H[4] + H[8];
  for (int i = 0; i < 16; ++i) qp[i] = 0.0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) qp[4 * i + j] = H[3 * i + j];
  qp[15] = 1e-6 * tr;
  for (int i = 0; i < 3; ++i) qp[QP_XC + i] = w[W_AC + i] = a_c[i];
  qp[QP_XC + 3] = w[W_ZU] = z;
  for (int r = 0; r < 4; ++r) {
    for (int j = 0; j < 3; ++j) qp[QP_C + 4 * r + j] = RG[4 * r + j];
    qp[QP_C + 4 * r + 3] = Rn[r];
    qp[QP_D + r] = margin - RG[4 * r + 3];
    w[W_C + r] = c[r];
  }
  if (best >= margin) {
    sq_ds_finish(w, a_c, z, out);
    return 0;
  }
  return 1;
}

/* The cone margins (2 each) of n states S = [X, dX, ddXc] (n x 21), never relaxed; -1: a singular factor. */
int sq_ds_margins(terms_fn terms, int n, const double *S, const double *p, double mu, int om, int oh,
                  int oj, int ojd, double *t, double *w, double *qp, double *out, double *m) {
  for (int i = 0; i < n; ++i) {
    const double *s = S + 21 * i;
    if (sq_ds_distribute(terms, s, s + 7, s + 14, p, mu, -1e300, om, oh, oj, ojd, t, w, qp, out)) return -1;
    m[2 * i] = out[15], m[2 * i + 1] = out[16];
  }
  return 0;
}

/* One RK4 step of the plant with both feet held (mask 3) under torque u; x = [X, dX] (14).
   xout (14): the state after dt; sol0 (11): [ddX, F_hind, F_front] at x. Returns 0, or 1 if a
   contact solve failed. */
int sq_ds_rk4(solve_fn solve, const double *x, const double *u, const double *p, double dt,
              double *xout, double *sol0) {
  double k[4][14], xs[14], r[11];
  for (int s = 0; s < 4; ++s) {
    const double *xi = x;
    if (s > 0) {
      const double c = s == 3 ? dt : dt / 2;
      for (int i = 0; i < 14; ++i) xs[i] = x[i] + c * k[s - 1][i];
      xi = xs;
    }
    if (solve(xi, xi + 7, u, p, 3, s == 0 ? sol0 : r)) return 1;
    const double *acc = s == 0 ? sol0 : r;
    for (int i = 0; i < 7; ++i) { k[s][i] = xi[7 + i]; k[s][7 + i] = acc[i]; }
  }
  for (int i = 0; i < 14; ++i) xout[i] = x[i] + dt / 6 * (k[0][i] + 2 * k[1][i] + 2 * k[2][i] + k[3][i]);
  return 0;
}
"""
