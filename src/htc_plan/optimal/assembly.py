"""A casadi NLP of window-structured stages, with its derivatives assembled stage by stage.

Stage k's cost and constraints depend on one window of the variable vector,
w[stride·k : stride·k + width], and on its own parameters. Each stage's cost, constraints and
first and second derivatives are small SX functions mapped over the grid; the global Jacobian
and Hessian are their blocks placed by constant index maps. Building an NLP so takes a fraction
of a second for thousands of stages, where casadi's global symbolic differentiation of the same
graph takes seconds. Both forms of the optimal-control problem use it: the multiple-shooting
form (windows x_k, u_k, x_k+1) and the spline form (windows of spline coefficients).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class WindowNLP:
    """Symbolic NLP (MX) and its assembled derivative functions, named as nlpsol's options."""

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


def _blocks(local: ca.Sparsity, n: int, row_step: int, col_step: int) -> tuple[np.ndarray, np.ndarray]:
    """Global (row, col) of every nonzero of n copies of a local pattern placed along a band."""
    r, c = (np.asarray(a, dtype=np.int64) for a in local.get_triplet())
    k = np.arange(n)[:, None]
    return (k * row_step + r[None, :]).ravel(), (k * col_step + c[None, :]).ravel()


def window_nlp(stage: ca.Function, n: int, stride: int, upper_hessian: bool) -> WindowNLP:
    """The NLP Σ_k cost(z_k, p_k) s.t. g(z_k, p_k) for n stages, z_k the window at stride·k.

    stage(z, p) -> (cost, g) with SX inputs. The functions follow IPOPT's conventions when
    upper_hessian (grad_f returns (f, ∇f), hess_lag the upper triangle) and fatrop's otherwise
    (grad_f returns ∇f, hess_lag (∇L, ∇²L))."""
    width, npar, ng_s = stage.nnz_in(0), stage.nnz_in(1), stage.nnz_out(1)
    nv, ng = stride * n + width - stride, ng_s * n
    w = ca.MX.sym("w", nv)
    par = ca.MX.sym("p", npar * n)
    zi = (np.arange(n)[None, :] * stride + np.arange(width)[:, None]).ravel(order="F")
    zs = ca.reshape(w[zi.tolist()], width, n)
    ps = ca.reshape(par, npar, n)
    costs, cons = stage.map(n)(zs, ps)
    f, g = ca.sum2(costs), ca.vec(cons)

    z, p = ca.SX.sym("z", width), ca.SX.sym("p", npar)
    c_s, g_s = stage(z, p)
    lf, lg = ca.SX.sym("lf"), ca.SX.sym("lg", ng_s)

    jz = ca.jacobian(g_s, z)
    jac_s = ca.Function("jac_s", [z, p], [jz.nz[:]]).map(n)(zs, ps)
    r, c = _blocks(jz.sparsity(), n, ng_s, stride)
    jac = _scatter(r, c, (ng, nv), ca.vec(jac_s))

    gs = ca.Function("grad_s", [z, p], [ca.gradient(c_s, z)]).map(n)(zs, ps)
    grad_f = ca.densify(_scatter(zi, np.zeros_like(zi), (nv, 1), ca.vec(gs)))

    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    hs = ca.hessian(lf * c_s + ca.dot(lg, g_s), z)[0]
    if upper_hessian:
        hs = ca.triu(hs)
    hess_s = ca.Function("hess_s", [z, p, lf, lg], [hs.nz[:]]).map(n)(
        zs, ps, ca.repmat(lam_f, 1, n), ca.reshape(lam_g, ng_s, n))
    r, c = _blocks(hs.sparsity(), n, stride, stride)
    hess = _scatter(r, c, (nv, nv), ca.vec(hess_s))

    fns = {"jac_g": ca.Function("nlp_jac_g", [w, par], [g, jac])}
    if upper_hessian:
        fns["grad_f"] = ca.Function("nlp_grad_f", [w, par], [f, grad_f])
        fns["hess_lag"] = ca.Function("nlp_hess_l", [w, par, lam_f, lam_g], [hess])
    else:
        grad_lag = lam_f * grad_f + ca.mtimes(jac.T, lam_g)
        fns["grad_f"] = ca.Function("nlp_grad_f", [w, par], [grad_f])
        fns["hess_lag"] = ca.Function("nlp_hess_l", [w, par, lam_f, lam_g], [grad_lag, hess])
    return WindowNLP(w, par, f, g, fns)
