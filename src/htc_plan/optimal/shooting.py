"""The multiple-shooting form of the declared problem (for IPOPT and fatrop).

Variables x_0, u_0, x_1, u_1, ..., x_N (scaled, stage-wise for a banded KKT system); stage k sees
the window (x_k, u_k, x_k+1). Its constraints are the shooting gap x_k+1 − F(x_k, u_k) (exact
integration of the chains of integrators) followed by the declared limit rows, evaluated on
F(x_k, u_k) so that they depend on x_k and u_k alone, as fatrop's structure needs.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..model.machine import Machine
from .assembly import WindowNLP, window_nlp
from .declaration import Terms, data, features, integrate, scaled_rows, stage
from .vectors import NPAR, NU, NX, Data

STRIDE = NX + NU  # variables per stage
NZ = 2 * NX + NU  # variables one stage sees


def stage_function(m: Machine, h: float, terms: Terms) -> ca.Function:
    """stage(z, p) -> (cost, [gap, rows]) with z = [x_k, u_k, x_k+1] scaled, p the stage's NPAR:
    the gap's NX constraints, then the declared rows."""
    c = Data.of(ca.DM(data(m, h, terms)))
    z, p = ca.SX.sym("z", NZ), ca.SX.sym("p", NPAR)
    x, u = z[:NX] * c.x_scale, z[NX:STRIDE] * c.u_scale
    x1 = ca.vertcat(*integrate(x, u, c.h))
    s = stage(x, u, x1, p, c, features(m, terms))
    return ca.Function("stage", [z, p], [s.cost, ca.vertcat(z[STRIDE:] - x1 / c.x_scale, scaled_rows(s))])


def build(m: Machine, n: int, h: float, terms: Terms, solver: str
          ) -> WindowNLP:
    """The shooting NLP over n intervals of h seconds, with derivatives for `solver`."""
    return window_nlp(stage_function(m, h, terms), n, STRIDE, upper_hessian=(solver == "ipopt"))


def pack(x: np.ndarray, u: np.ndarray, x_scale: np.ndarray, u_scale: np.ndarray) -> np.ndarray:
    """The scaled variable vector of node states (N+1, NX) and controls (N, NU)."""
    n = len(u)
    w = np.empty(n * STRIDE + NX)
    body = w[: n * STRIDE].reshape(n, STRIDE)
    body[:, :NX], body[:, NX:] = x[:-1] / x_scale, u / u_scale
    w[n * STRIDE:] = x[-1] / x_scale
    return w


def unpack_variables(w: np.ndarray, n: int, x_scale: np.ndarray, u_scale: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    body = w[: n * STRIDE].reshape(n, STRIDE)
    x = np.vstack([body[:, :NX], w[n * STRIDE:][None, :]]) * x_scale
    return x, body[:, NX:] * u_scale
