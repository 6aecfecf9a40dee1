"""The banded Cholesky factorisation and solve of the interior-point method (optimal/bandsolve.py),
against dense numpy linear algebra and against scipy.linalg's own banded routines."""

import subprocess
import sys

import numpy as np
import pytest

from htc_plan.optimal.bandsolve import NotPositiveDefinite, cholesky, solve


def random_band(n: int, u: int, shift: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A symmetric matrix of half-bandwidth u (dense) and its upper banded storage (u + 1, n)."""
    rng = np.random.default_rng(seed)
    dense = np.zeros((n, n))
    for k in range(u + 1):
        v = rng.standard_normal(n - k)
        dense += np.diag(v, k) + (np.diag(v, -k) if k else 0.0)
    dense += shift * np.eye(n)
    ab = np.zeros((u + 1, n))
    for j in range(n):
        for i in range(max(0, j - u), j + 1):
            ab[u + i - j, j] = dense[i, j]
    return dense, ab


@pytest.mark.parametrize("n, u, seed", [(1, 0, 0), (7, 2, 1), (60, 11, 2), (300, 23, 3)])
def test_solve_against_dense_numpy(n, u, seed):
    dense, ab = random_band(n, u, 4.0 * (u + 1), seed)
    b = np.random.default_rng(seed + 10).standard_normal(n)
    x = solve(cholesky(ab), b)
    assert np.allclose(dense @ x, b, rtol=0, atol=1e-10)
    assert np.allclose(x, np.linalg.solve(dense, b), rtol=1e-10, atol=1e-12)


def test_the_factor_is_scipys():
    from scipy.linalg import cho_solve_banded, cholesky_banded

    _, ab = random_band(80, 6, 30.0, 5)
    b = np.arange(80.0)
    c = cholesky(ab)
    assert np.array_equal(c, cholesky_banded(ab, lower=False))
    assert np.array_equal(solve(c, b), cho_solve_banded((c, False), b))


def test_the_regularised_factor_leaves_its_matrix_and_is_the_same_in_place():
    """windows.factorise factorises a Fortran-ordered copy in place: the matrix handed to it is
    unchanged (it is tried again with a larger δ where a factorisation fails), and the factor is
    the one of a plain copy; an indefinite matrix is regularised to the δ that works."""
    from htc_plan.optimal.windows import factorise

    _, ab = random_band(90, 5, 30.0, 8)
    kept = ab.copy()
    c, delta = factorise(ab, 0.0)
    assert delta == 0.0 and np.array_equal(ab, kept) and np.array_equal(c, cholesky(ab.copy()))
    _, bad = random_band(40, 3, -10.0, 7)
    kept = bad.copy()
    c, delta = factorise(bad, 0.0)
    shifted = bad.copy()
    shifted[-1] += delta
    assert delta > 0.0 and np.array_equal(bad, kept) and np.array_equal(c, cholesky(shifted))


def test_an_indefinite_matrix_is_refused():
    _, ab = random_band(40, 3, -10.0, 7)
    with pytest.raises(NotPositiveDefinite):
        cholesky(ab)


def test_scipy_linalg_imported_afterwards_still_works():
    """Loading the LAPACK wrapper alone must not break a later `import scipy.linalg`, nor need it."""
    code = ("import sys, numpy as np\nfrom htc_plan.optimal.bandsolve import cholesky, lapack\n"
            "c = cholesky(np.array([[0.0, 1.0], [4.0, 5.0]]))\n"
            "alone = 'scipy.linalg' not in sys.modules\n"
            "import scipy.linalg\nd = scipy.linalg.cholesky_banded(np.array([[0.0, 1.0], [4.0, 5.0]]))\n"
            "print(alone, bool(np.array_equal(c, d)), scipy.linalg.lapack.dpbtrf is not None)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.split() == ["True", "True", "True"]
