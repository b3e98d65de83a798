"""The C source of the double-support controller's whole command (compiled by :mod:`~.kernel`).

:meth:`semiquad.walk.double_support.controller.DoubleSupportController.command` at one sample, in one call:

* ``sq_ds_reference``: X_r, dX_r, ddX_r of
  :meth:`semiquad.walk.double_support.reconfiguration.ReconfigurationPlan.reference`
  (the spline interval of ``bisect.bisect_right``, the same clamps, the rows [d^3, d^2, d, 1],
  [3 d^2, 2 d, 1, 0], [6 d, 2, 0, 0] times the interval's coefficients; after T the goal at rest);
* ``sq_ds_command``: the tracking error e = X_r - X (angles wrapped by the IEEE remainder, exact like
  ``math.remainder``), ddX_c = ddX_r + K_d (dX_r - dX) + K_p e, the distribution of
  :mod:`semiquad.walk.double_support.distribute_c`, and, where the torque leaves the motors' limits, the
  torque-limited branch;
* ``sq_ds_limited``: ``distribute(tau_max=)`` of :mod:`semiquad.walk.double_support.force_distribution` from the
  distribution's workspace: u = u_0 + U_a a + u_z z, the internal force nearest the unlimited one
  within |u| <= tau_max at a_c (the cone margins' maximum clamped, they are concave in z), else the
  QP's 8 torque rows beside the 4 cone rows;
* ``sq_ds_command_qp``: the command from the QP's (a, z) (the QP itself, DAQP, runs in Python).

The torque is finally clipped to the limits (where no command meets cones and limits together), as
``np.clip``. Layouts: the controller's constants ``cfg`` (CFG_*) and the per-thread scratch ``s``
(S_*), both double arrays; their offsets are the Python constants below, written into the source.
Units: t [s], angles [rad], forces [N], torques [N m], gains kp [1/s^2], kd [1/s].
"""

from __future__ import annotations

# the controller's constants: T, kp, kd, mu, margin, whether limited, tau_max (4), knot count,
# the model's step_terms offsets (M, h, J, Jd), the goal (7), the knots (n), the coefficients (n - 1, 4, 7)
CFG = {"DURATION": 0, "KP": 1, "KD": 2, "MU": 3, "MARGIN": 4, "HAS_TAU": 5, "TAU": 6, "N": 10, "OFFS": 11,
       "GOAL": 15, "KNOTS": 22}
# the scratch: X (7), dX (7), t, out (u 4, F 4, ddX 7, margins 2), e (7), the QP's (a, z), QP data
# (80: W 16, xc 4, C 12 x 4, d 12), the distribution's workspace (101), the model's step_terms buffer
S = {"X": 0, "DX": 7, "T": 14, "OUT": 15, "E": 32, "A": 39, "QP": 43, "W": 123, "TERMS": 224}
QP = {"W": 0, "XC": 16, "C": 20, "D": 68}  # offsets in the QP data (as QP_* of ds_distribute_c)

_DEFINES = "".join(f"#define CFG_{k} {v}\n" for k, v in CFG.items()) + "".join(
    f"#define S_{k} {v}\n" for k, v in S.items()
)

COMMAND_C = "\n" + _DEFINES + r"""
#define TWO_PI 6.283185307179586

static int bisect_right(const double *a, int n, double x) {
  int lo = 0, hi = n;
  while (lo < hi) {
    int mid = (lo + hi) / 2;
    if (x < a[mid]) hi = mid; else lo = mid + 1;
  }
  return lo;
}

/* r (21): X_r, dX_r, ddX_r at t. */
void sq_ds_reference(const double *cfg, double t, double *r) {
  if (t >= cfg[CFG_DURATION]) {
    for (int i = 0; i < 7; ++i) r[i] = cfg[CFG_GOAL + i], r[7 + i] = 0.0, r[14 + i] = 0.0;
    return;
  }
  if (0.0 > t) t = 0.0;
  const int n = (int)cfg[CFG_N];
  const double *x = cfg + CFG_KNOTS;
  int i = bisect_right(x, n, t) - 1;
  if (i < 0) i = 0;
  if (i > n - 2) i = n - 2;
  const double d = t - x[i];
  const double V[3][4] = {{d * d * d, d * d, d, 1.0}, {3 * d * d, 2 * d, 1.0, 0.0}, {6 * d, 2.0, 0.0, 0.0}};
  const double *c = x + n + 28 * i; /* this interval's coefficients (4 x 7), highest power first */
  for (int row = 0; row < 3; ++row)
    for (int col = 0; col < 7; ++col) {
      double s = 0.0;
      for (int j = 0; j < 4; ++j) s += V[row][j] * c[7 * j + col];
      r[7 * row + col] = s;
    }
}

static int within(const double *u, const double *tau) {
  for (int c = 0; c < 4; ++c)
    if (!(fabs(u[c]) <= tau[c])) return 0;
  return 1;
}

static void clip(double *u, const double *tau) {
  for (int c = 0; c < 4; ++c) {
    double v = u[c] < -tau[c] ? -tau[c] : u[c];
    u[c] = v > tau[c] ? tau[c] : v;
  }
}

/* The torque-limited distribution from the workspace w and the cone rows' QP data of the last
   sq_ds_distribute: 0 with out filled (the limits held at a_c), or 2 with the 12-row QP in qp. */
int sq_ds_limited(double *w, const double *tau, double margin, double *qp, double *out) {
  const double *Gf = w + W_GF, *nv = w + W_N, *Ja = w + W_JA, *a = w + W_AC, *cl = w + W_C, *Rn = qp + QP_C + 3;
  double u0[4], Ua[12], uz[4], ua[4];
  for (int c = 0; c < 4; ++c) { /* Ja^T = J[:, 3:]^T: (Ja^T)[c][r] = Ja[r][c] */
    double sf = 0.0, sn = 0.0, sg[3] = {0.0, 0.0, 0.0};
    for (int r = 0; r < 4; ++r) {
      sf += Ja[4 * r + c] * Gf[4 * r + 3];
      sn += Ja[4 * r + c] * nv[r];
      for (int j = 0; j < 3; ++j) sg[j] += Ja[4 * r + c] * Gf[4 * r + j];
    }
    u0[c] = w[W_WP + 3 + c] - sf;
    uz[c] = -sn;
    for (int j = 0; j < 3; ++j) Ua[3 * c + j] = w[W_MZ + 3 * (3 + c) + j] - sg[j];
    ua[c] = u0[c] + (Ua[3 * c] * a[0] + Ua[3 * c + 1] * a[1] + Ua[3 * c + 2] * a[2]);
  }
  double z = w[W_ZU], lo = -INFINITY, hi = INFINITY;
  int held = 1;
  for (int c = 0; c < 4 && held; ++c) {
    if (fabs(uz[c]) < 1e-12) {
      if (fabs(ua[c]) > tau[c]) held = 0;
      continue;
    }
    const double z1 = (-tau[c] - ua[c]) / uz[c], z2 = (tau[c] - ua[c]) / uz[c];
    const double zlo = z2 < z1 ? z2 : z1, zhi = z2 > z1 ? z2 : z1; /* Python's min, max */
    if (zlo > lo) lo = zlo;
    if (zhi < hi) hi = zhi;
  }
  if (held && lo > hi) held = 0;
  if (held) { /* Python's min(max(z, lo), hi) */
    const double m = lo > z ? lo : z;
    z = hi < m ? hi : m;
  }
  double best = INFINITY;
  int nan = 0;
  for (int r = 0; r < 4; ++r) {
    const double e = cl[r] + Rn[4 * r] * z;
    if (e != e) nan = 1; else if (e < best) best = e;
  }
  if (nan) best = NAN; /* np.min */
  if (held && !(best < margin)) {
    sq_ds_finish(w, a, z, out);
    return 0;
  }
  qp[QP_XC + 3] = z;
  for (int c = 0; c < 4; ++c) {
    for (int j = 0; j < 3; ++j) qp[QP_C + 4 * (4 + c) + j] = -Ua[3 * c + j], qp[QP_C + 4 * (8 + c) + j] = Ua[3 * c + j];
    qp[QP_C + 4 * (4 + c) + 3] = -uz[c], qp[QP_C + 4 * (8 + c) + 3] = uz[c];
    qp[QP_D + 4 + c] = u0[c] - tau[c];
    qp[QP_D + 8 + c] = -tau[c] - u0[c];
  }
  return 2;
}

/* The command at s[S_T], s[S_X], s[S_DX]: 0 done (out, e), 1 the cone rows' QP needed, 2 the 12-row
   QP needed, -1 a singular factorization, -2 an infinite angle error (math.remainder raises). */
int sq_ds_command(terms_fn terms, const double *p, const double *cfg, double *s) {
  double ref[21], ddXc[7];
  const double *X = s + S_X, *dX = s + S_DX, kp = cfg[CFG_KP], kd = cfg[CFG_KD];
  double *e = s + S_E;
  sq_ds_reference(cfg, s[S_T], ref);
  for (int i = 0; i < 7; ++i) {
    double v = ref[i] - X[i];
    if (i >= 2) {
      if (isinf(v)) return -2;
      v = remainder(v, TWO_PI);
    }
    e[i] = v;
    ddXc[i] = ref[14 + i] + kd * (ref[7 + i] - dX[i]) + kp * v;
  }
  const double *o = cfg + CFG_OFFS;
  int st = sq_ds_distribute(terms, X, dX, ddXc, p, cfg[CFG_MU], cfg[CFG_MARGIN], (int)o[0], (int)o[1], (int)o[2],
                            (int)o[3], s + S_TERMS, s + S_W, s + S_QP, s + S_OUT);
  if (st != 0 || cfg[CFG_HAS_TAU] == 0.0 || within(s + S_OUT, cfg + CFG_TAU)) return st;
  st = sq_ds_limited(s + S_W, cfg + CFG_TAU, cfg[CFG_MARGIN], s + S_QP, s + S_OUT);
  if (st == 0) clip(s + S_OUT, cfg + CFG_TAU);
  return st;
}

/* The command from the QP's (a, z) in s[S_A] (rows: 4 or 12): 3 done (relaxed), 0 done after the
   limited branch held, 2 the 12-row QP needed (the cone rows' answer left the limits). */
int sq_ds_command_qp(const double *cfg, double *s, int rows) {
  sq_ds_finish(s + S_W, s + S_A, s[S_A + 3], s + S_OUT);
  if (cfg[CFG_HAS_TAU] == 0.0) return 3;
  int st = 3;
  if (rows == 4 && !within(s + S_OUT, cfg + CFG_TAU)) {
    st = sq_ds_limited(s + S_W, cfg + CFG_TAU, cfg[CFG_MARGIN], s + S_QP, s + S_OUT);
    if (st == 2) return 2;
  }
  clip(s + S_OUT, cfg + CFG_TAU);
  return st;
}
"""
