"""vbi_ros.physics.linalg (numpy's dense LAPACK for small models, scipy's banded LAPACK
for large ones) against scipy.linalg directly."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.linalg import lapack

from vbi_ros.physics import linalg
from vbi_ros.physics.beam import Bridge


def random_spd_banded(n, u, rng):
    """Upper banded storage (u + 1, n) of a random SPD band matrix, and the dense matrix."""
    a = np.zeros((n, n))
    for d in range(1, min(u, n - 1) + 1):
        v = rng.standard_normal(n - d)
        a += np.diag(v, d) + np.diag(v, -d)
    a += np.diag(2.0 * u + 1.0 + rng.random(n))        # diagonally dominant: positive definite
    ab = np.zeros((u + 1, n))
    for d in range(min(u, n - 1) + 1):
        ab[u - d, d:] = np.diagonal(a, d)
    return ab, a


@pytest.mark.parametrize("n", [1, 2, 5, 80, linalg.DENSE_LIMIT, linalg.DENSE_LIMIT + 1])
def test_factor_and_solve_equal_lapack_to_rounding(n):
    rng = np.random.default_rng(n)
    ab, a = random_spd_banded(n, 3, rng)
    np.testing.assert_array_equal(linalg.symmetric_from_banded(ab), a)
    np.testing.assert_array_equal(linalg.sparse_from_banded(ab).toarray(), a)
    diagonal = ab[3:]                                  # u = 0: the modal bridge's storage
    np.testing.assert_array_equal(linalg.sparse_from_banded(diagonal).toarray(), np.diag(ab[3]))
    factor = linalg.cholesky_banded(ab)
    ref, info = lapack.dpbtrf(ab)
    assert info == 0
    np.testing.assert_allclose(factor, ref, rtol=1e-13, atol=1e-13)
    b = rng.standard_normal((n, 3))
    x = linalg.cho_solve_banded(factor, b)
    np.testing.assert_allclose(x, lapack.dpbtrs(ref, b)[0], rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(a @ x, b, rtol=1e-12, atol=1e-12)
    assert linalg.cho_solve_banded(factor, b[:, 0]).shape == (n,)


@pytest.mark.parametrize("n", [10, linalg.DENSE_LIMIT + 1])
def test_not_positive_definite_is_refused(n):
    ab, _ = random_spd_banded(n, 3, np.random.default_rng(0))
    ab[3, n // 2] = -1.0
    with pytest.raises(np.linalg.LinAlgError):
        linalg.cholesky_banded(ab)


def test_generalized_eigenvalues_equal_scipy():
    b = Bridge(30.0, 27.5e9, 0.175, 1000.0, 40, 0.0)
    k, m = b.stiffness.toarray(), b.mass.toarray()
    ours = linalg.eigvalsh_generalized(k, m, 10)
    ref = scipy.linalg.eigh(k, m, eigvals_only=True, subset_by_index=[0, 9])
    np.testing.assert_allclose(ours, ref, rtol=1e-9)       # the lowest of a 6.6e7-wide spectrum
    with pytest.raises(np.linalg.LinAlgError):
        linalg.eigvalsh_generalized(k, -m)
