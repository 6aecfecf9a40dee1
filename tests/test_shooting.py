"""The stage-wise assembled derivatives of the shooting NLP against casadi's own."""

import casadi as ca
import numpy as np
import pytest

from htc_plan.model.machine import default_machine
from htc_plan.optimal import declaration, shooting


@pytest.mark.parametrize("solver", ["ipopt", "fatrop"])
def test_assembled_derivatives_match_casadi(solver):
    n = 7
    pieces = shooting.build(default_machine(), n, 0.05, declaration.Terms((1.0, 2.0, 0.5), 1e-6), solver)
    w, par, f, g = pieces.w, pieces.par, pieces.f, pieces.g
    rng = np.random.default_rng(1)
    wv, pv = rng.normal(size=w.shape[0]), rng.normal(size=par.shape[0])
    lam_f, lam_g = 0.7, rng.normal(size=g.shape[0])
    jac_ref = ca.Function("j", [w, par], [ca.jacobian(g, w)])(wv, pv)
    g_val, jac = pieces.functions["jac_g"](wv, pv)
    assert np.allclose(np.array(ca.densify(jac)), np.array(ca.densify(jac_ref)), atol=1e-12)
    lag = lam_f * f + ca.dot(ca.DM(lam_g), g)
    hess_ref = ca.Function("h", [w, par], [ca.hessian(lag, w)[0]])(wv, pv)
    grad_ref = ca.Function("gr", [w, par], [ca.gradient(f, w)])(wv, pv)
    if solver == "ipopt":
        hess = pieces.functions["hess_lag"](wv, pv, lam_f, lam_g)
        assert hess.sparsity().is_triu()
        assert np.allclose(np.array(ca.densify(hess)), np.triu(np.array(ca.densify(hess_ref))), atol=1e-9)
        _, grad = pieces.functions["grad_f"](wv, pv)
    else:
        grad_lag, hess = pieces.functions["hess_lag"](wv, pv, lam_f, lam_g)
        assert np.allclose(np.array(ca.densify(hess)), np.array(ca.densify(hess_ref)), atol=1e-9)
        lag_grad_ref = ca.Function("lg", [w, par], [ca.gradient(lag, w)])(wv, pv)
        assert np.allclose(np.array(grad_lag), np.array(lag_grad_ref), atol=1e-9)
        grad = pieces.functions["grad_f"](wv, pv)
    assert np.allclose(np.array(grad), np.array(grad_ref), atol=1e-12)
