"""The multiple-shooting NLP of the optimal planner, with derivatives assembled stage by stage.

One stage couples the node state x_k, the interval's control u_k and the next node x_{k+1}
(15 scaled variables, stored contiguously: x0, u0, x1, u1, ..., xN). Its cost, constraints and
their first and second derivatives are small SX functions, mapped over the grid; the global
Jacobian and Hessian are these blocks placed by constant index maps. Building the NLP so takes
a fraction of a second for thousands of stages, where casadi's global symbolic differentiation
of the same graph takes seconds, and each evaluation is one mapped call.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model.kinematics import cabin_g, cabin_g_rate
from ..model.machine import Machine

NX, NU = 6, 3
NZ = 2 * NX + NU  # variables of one stage
NG = NX + 9  # constraints of one stage: gap (6), onset at both ends (6), G range (3)
NG_END = 3  # G range at the last node


@dataclass(frozen=True)
class Scales:
    """Physical value = scale × decision variable."""

    x: np.ndarray
    u: np.ndarray


def jerk_bound(m: Machine) -> float:
    """A numerical safeguard on the arm's jerk (rad/s³), ten times the jerk whose tangential load
    alone would change G at the fastest onset limit; the onset constraints bind long before it."""
    return 10.0 * max(a.max_onset for a in m.axes) * m.gravity_m_per_s2 / m.arm_length_m


def input_limits(m: Machine) -> np.ndarray:
    """Largest |input|: arm jerk (rad/s³, jerk_bound), roll and pitch accelerations (rad/s²)."""
    return np.array([jerk_bound(m), m.roll.max_acceleration, m.pitch.max_acceleration])


def value_ranges(m: Machine) -> np.ndarray:
    """(3, 2) low and high of arm speed (rad/s), roll and pitch (rad); ±inf where there is no limit."""
    vmax = m.arm.max_speed if m.arm.max_speed is not None else np.inf
    angles = [(j.min_angle, j.max_angle) if j.min_angle is not None and j.max_angle is not None
              else (-np.inf, np.inf) for j in (m.roll, m.pitch)]
    return np.array([(-vmax, vmax), *angles])


def scales(m: Machine) -> Scales:
    rate = 2.0  # rad/s, roll and pitch rates (no machine limit; a typical magnitude)
    return Scales(
        x=np.array([m.arm.max_speed or 4.0, max(m.arm.max_acceleration, 1e-3), 1.0, rate, 1.0, rate]),
        u=np.array([jerk_bound(m), max(m.roll.max_acceleration, 1e-3), max(m.pitch.max_acceleration, 1e-3)]),
    )


def step_matrices(h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact integration over h (s) of the chains (ψ̇, ψ̈ | jerk), (φ, φ̇ | φ̈), (θ, θ̇ | θ̈)."""
    a = np.eye(NX)
    b = np.zeros((NX, NU))
    for i, (p, r) in enumerate(((0, 1), (2, 3), (4, 5))):
        a[p, r] = h
        b[p, i] = h * h / 2
        b[r, i] = h
    return a, b


def stage_functions(m: Machine, h: float, weights: tuple[float, float, float], reg: float
                    ) -> tuple[ca.Function, ca.Function]:
    """stage(z, p) -> (cost, g) with z = [x_k, u_k, x_{k+1}] scaled, p = [G_ref (3), weight (s)];
    end(x_N, p) -> (cost, G range)."""
    d, g = m.arm_length_m, m.gravity_m_per_s2
    sc = scales(m)
    a_mat, b_mat = step_matrices(h)
    onset = np.array([ax.max_onset for ax in m.axes])
    w = ca.DM(list(weights))
    z = ca.SX.sym("z", NZ)
    p = ca.SX.sym("p", 4)
    x, u, zn = z[:NX] * sc.x, z[NX:NX + NU] * sc.u, z[NX + NU:]
    gx = ca.vertcat(*cabin_g(x[0], x[1], x[2], x[4], d, g))
    rate0 = ca.vertcat(*cabin_g_rate(x[0], x[1], u[0], x[2], x[3], x[4], x[5], d, g))
    x1 = ca.DM(a_mat) @ x + ca.DM(b_mat) @ u  # the state at the interval's end, from x and u alone
    rate1 = ca.vertcat(*cabin_g_rate(x1[0], x1[1], u[0], x1[2], x1[3], x1[4], x1[5], d, g))
    gap = zn - x1 / sc.x  # x_{k+1} − F(x_k, u_k), the form fatrop's structure needs
    err = gx - p[:3]
    v = z[NX:NX + NU]
    cost = p[3] * ca.dot(w, err * err) + reg * h * ca.dot(v, v)
    stage = ca.Function("stage", [z, p], [cost, ca.vertcat(gap, rate0 / onset, rate1 / onset, gx)])
    xe = ca.SX.sym("xe", NX)
    xs = xe * sc.x
    ge = ca.vertcat(*cabin_g(xs[0], xs[1], xs[2], xs[4], d, g))
    end = ca.Function("end", [xe, p], [p[3] * ca.dot(w, (ge - p[:3]) ** 2), ge])
    return stage, end


@dataclass(frozen=True)
class _Pieces:
    """Symbolic NLP and its assembled derivatives (MX)."""

    w: ca.MX
    par: ca.MX
    f: ca.MX
    g: ca.MX
    functions: dict[str, ca.Function]


def _scatter(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int], values: ca.MX) -> ca.MX:
    """A sparse MX matrix holding values at (rows, cols); repeated positions are summed."""
    lin = cols.astype(np.int64) * shape[0] + rows
    uniq, inverse = np.unique(lin, return_inverse=True)
    sp = ca.Sparsity.triplet(shape[0], shape[1], (uniq % shape[0]).tolist(), (uniq // shape[0]).tolist())
    if len(uniq) == len(lin):
        order = np.empty(len(lin), dtype=np.int64)
        order[inverse] = np.arange(len(lin))
        return ca.MX(sp, values[order.tolist()])
    summing = ca.DM(ca.Sparsity.triplet(len(uniq), len(lin), inverse.tolist(), list(range(len(lin)))), 1.0)
    return ca.MX(sp, ca.mtimes(summing, values))


def _blocks(local: ca.Sparsity, n: int, row_step: int, col_step: int, row0: int = 0, col0: int = 0
            ) -> tuple[np.ndarray, np.ndarray]:
    """Global (row, col) of every nonzero of n copies of a local pattern placed along a band."""
    r, c = (np.asarray(a, dtype=np.int64) for a in local.get_triplet())
    k = np.arange(n)[:, None]
    return (row0 + k * row_step + r[None, :]).ravel(), (col0 + k * col_step + c[None, :]).ravel()


def build(m: Machine, n: int, h: float, weights: tuple[float, float, float], reg: float, solver: str
          ) -> _Pieces:
    """The NLP over n intervals of h seconds, with jac_g, grad_f and hess_lag for `solver`."""
    stage, end = stage_functions(m, h, weights, reg)
    nv, ng = n * (NX + NU) + NX, n * NG + NG_END
    w = ca.MX.sym("w", nv)
    par = ca.MX.sym("p", 4 * (n + 1))
    zi = (np.arange(n)[None, :] * (NX + NU) + np.arange(NZ)[:, None]).ravel(order="F")
    zs = ca.reshape(w[zi.tolist()], NZ, n)
    ps = ca.reshape(par[: 4 * n], 4, n)
    xe, pe = w[nv - NX:], par[4 * n:]
    costs, cons = stage.map(n)(zs, ps)
    cost_e, g_e = end(xe, pe)
    f = ca.sum2(costs) + cost_e
    g = ca.vertcat(ca.vec(cons), g_e)

    z, p = ca.SX.sym("z", NZ), ca.SX.sym("p", 4)
    c_s, g_s = stage(z, p)
    xz = ca.SX.sym("x", NX)
    c_e, g_e_s = end(xz, p)
    lf, lg, lge = ca.SX.sym("lf"), ca.SX.sym("lg", NG), ca.SX.sym("lge", NG_END)

    # Jacobian of g: stage k rows [NG·k, +NG), columns [9k, +15); the end rows after them.
    jz, je = ca.jacobian(g_s, z), ca.jacobian(g_e_s, xz)
    jac_s = ca.Function("jac_s", [z, p], [jz.nz[:]]).map(n)(zs, ps)
    jac_e = ca.Function("jac_e", [xz, p], [je.nz[:]])(xe, pe)
    r1, c1 = _blocks(jz.sparsity(), n, NG, NX + NU)
    r2, c2 = _blocks(je.sparsity(), 1, 0, 0, n * NG, nv - NX)
    jac = _scatter(np.concatenate([r1, r2]), np.concatenate([c1, c2]), (ng, nv),
                   ca.vertcat(ca.vec(jac_s), jac_e))

    # Gradient of f.
    gs = ca.Function("grad_s", [z, p], [ca.gradient(c_s, z)]).map(n)(zs, ps)
    ge = ca.Function("grad_e", [xz, p], [ca.gradient(c_e, xz)])(xe, pe)
    rows = np.concatenate([zi, np.arange(nv - NX, nv)])
    grad_f = ca.densify(_scatter(rows, np.zeros_like(rows), (nv, 1), ca.vertcat(ca.vec(gs), ge)))

    # Hessian of the Lagrangian: the dynamics are linear, so each stage's block is its own.
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    lgs = ca.reshape(lam_g[: n * NG], NG, n)
    lge_m = lam_g[n * NG:]
    lag_s = lf * c_s + ca.dot(lg, g_s)
    lag_e = lf * c_e + ca.dot(lge, g_e_s)
    hs, he = ca.hessian(lag_s, z)[0], ca.hessian(lag_e, xz)[0]
    if solver == "ipopt":
        hs, he = ca.triu(hs), ca.triu(he)
    hess_s = ca.Function("hess_s", [z, p, lf, lg], [hs.nz[:]]).map(n)(zs, ps, ca.repmat(lam_f, 1, n), lgs)
    hess_e = ca.Function("hess_e", [xz, p, lf, lge], [he.nz[:]])(xe, pe, lam_f, lge_m)
    r1, c1 = _blocks(hs.sparsity(), n, NX + NU, NX + NU)
    r2, c2 = _blocks(he.sparsity(), 1, 0, 0, nv - NX, nv - NX)
    hess = _scatter(np.concatenate([r1, r2]), np.concatenate([c1, c2]), (nv, nv),
                    ca.vertcat(ca.vec(hess_s), hess_e))

    fns = {"jac_g": ca.Function("nlp_jac_g", [w, par], [g, jac])}
    if solver == "ipopt":
        fns["grad_f"] = ca.Function("nlp_grad_f", [w, par], [f, grad_f])
        fns["hess_lag"] = ca.Function("nlp_hess_l", [w, par, lam_f, lam_g], [hess])
    else:
        grad_lag = lam_f * grad_f + ca.mtimes(jac.T, lam_g)
        fns["grad_f"] = ca.Function("nlp_grad_f", [w, par], [grad_f])
        fns["hess_lag"] = ca.Function("nlp_hess_l", [w, par, lam_f, lam_g], [grad_lag, hess])
    return _Pieces(w, par, f, g, fns)
