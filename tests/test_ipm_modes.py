"""The interior-point method's modes and exits that an ordinary solve does not show: the switch
to monotone mode, feasibility restoration that succeeds and that fails, and the Newton matrix's
regularisation, which must not hide a LAPACK error (problems built as in test_ipm.py)."""

import numpy as np
import pytest

from htc_plan.optimal import bandsolve
from htc_plan.optimal.windows import factorise


def test_factorise_regularises_an_indefinite_matrix_but_lets_an_illegal_argument_through(monkeypatch):
    """A matrix that is not positive definite (dpbtrf's info > 0) is regularised to the δ that
    works; dpbtrf's report of an illegal argument (info < 0, a bug in the call) is a ValueError
    that comes through at once, not a reason to try larger δ."""
    ab = np.array([[0.0, 1.0, 1.0], [-1.0, 4.0, 4.0]])  # its first leading minor is −1
    c, delta = factorise(ab, 0.0)
    shifted = ab.copy()
    shifted[-1] += delta
    assert delta > 1.0 and c is not None and np.array_equal(c, bandsolve.cholesky(shifted))

    calls = []

    class Illegal:
        @staticmethod
        def dpbtrf(band, lower, overwrite_ab):
            calls.append(band.copy())
            return band, -3

    monkeypatch.setattr(bandsolve, "lapack", lambda: Illegal)
    with pytest.raises(ValueError, match="illegal value") as raised:
        factorise(ab, 0.0)
    assert not isinstance(raised.value, bandsolve.NotPositiveDefinite)
    assert len(calls) == 1 and np.array_equal(calls[0], ab)
