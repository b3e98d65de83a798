"""The double-support force distribution as the walk computed it before DAQP (issue 14): the active
sets of the cone QP enumerated, SVD bases, separate model calls. The reference that
semiquad.walk.double_support.force_distribution.distribute must reproduce (tests/test_double_support.py)."""

from __future__ import annotations

import numpy as np


def active_set_qp(W, xc, C, d):
    """min 1/2 (x - xc)^T W (x - xc) s.t. C x >= d by enumerating the active sets: the feasible KKT
    point of least cost, else the point of least violation."""
    m, n = C.shape
    best, best_cost, least, least_viol = None, np.inf, xc, np.inf
    for mask in range(1 << m):
        A = [i for i in range(m) if mask >> i & 1]
        k = len(A)
        if k > n:
            continue
        K = np.zeros((n + k, n + k))
        K[:n, :n] = W
        K[:n, n:] = -C[A].T
        K[n:, :n] = C[A]
        try:
            sol = np.linalg.solve(K, np.concatenate([W @ xc, d[A]]))
        except np.linalg.LinAlgError:
            continue
        x, lam = sol[:n], sol[n:]
        viol = float(np.max(d - C @ x, initial=0.0))
        if viol < least_viol:
            least, least_viol = x, viol
        if viol <= 1e-9 and np.all(lam >= -1e-9):
            cost = float((x - xc) @ W @ (x - xc))
            if cost < best_cost:
                best, best_cost = x, cost
    return best if best is not None else least


def maxmin_lines(c, d):
    cands = [0.0]
    for i in range(len(c)):
        for j in range(i + 1, len(c)):
            if abs(d[i] - d[j]) > 1e-12:
                cands.append((c[j] - c[i]) / (d[i] - d[j]))
    cands = np.array(cands)
    vals = np.min(c[:, None] + d[:, None] * cands[None, :], axis=0)
    k = int(np.argmax(vals))
    return float(cands[k]), float(vals[k])


def reference_distribute(m, X, dX, ddXc, *, mu, margin):
    """(u, F (4,), ddX, relaxed) by the pre-DAQP code."""
    M = m.mass_matrix(X)
    h = m.bias(X, dX)
    Jg = m.joint_jacobians(X)
    J = np.concatenate([Jg[0], Jg[5]], axis=0)
    Jd = m.joint_jacobian_dot_dq(X, dX)
    Jddq = np.concatenate([Jd[0], Jd[5]])
    ddXp = -np.linalg.pinv(J) @ Jddq
    Z = np.linalg.svd(J)[2][4:].T
    H = Z.T @ M @ Z
    a_c = np.linalg.solve(H, Z.T @ M @ (ddXc - ddXp))
    Jb, Ja = J[:, :3], J[:, 3:]
    nvec = np.linalg.svd(Jb.T)[2][3]
    R = np.array([[-1, mu, 0, 0], [1, mu, 0, 0], [0, 0, -1, mu], [0, 0, 1, mu]], float)

    def forces(a):
        w = M @ (ddXp + Z @ a) + h
        return w, np.linalg.lstsq(Jb.T, w[:3], rcond=None)[0]

    w, F0 = forces(a_c)
    z, best = maxmin_lines(R @ F0, R @ nvec)
    relaxed, a = False, a_c
    if best < margin:
        relaxed = True
        f0 = forces(np.zeros(3))[1]
        G = np.stack([forces(e)[1] - f0 for e in np.eye(3)], axis=1)
        C = np.concatenate([R @ G, (R @ nvec)[:, None]], axis=1)
        W = np.zeros((4, 4))
        W[:3, :3] = H
        W[3, 3] = 1e-6 * float(np.trace(H))
        x = active_set_qp(W, np.concatenate([a_c, [z]]), C, margin - R @ f0)
        a, z = x[:3], float(x[3])
        w, F0 = forces(a)
    F = F0 + nvec * z
    return w[3:] - Ja.T @ F, F, ddXp + Z @ a, relaxed
