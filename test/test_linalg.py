"""vbi_ros.physics.linalg (numpy's dense LAPACK for small models, scipy's banded LAPACK
for large ones) against scipy.linalg directly."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.linalg import lapack

from references import hermite_beam_frequencies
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


PAPER = dict(length=30.0, elastic_modulus=27.5e9, second_moment_of_area=0.175, mass_per_length=1000.0)


@pytest.mark.parametrize("elements", [2, 3, 7, 12])
def test_the_meshs_closed_form_frequencies_equal_lapack_on_small_meshes(elements):
    """The reference itself: on meshes small enough for rounding not to matter, the
    dispersion relation of test/references.py is LAPACK's generalized eigenproblem of
    the assembled matrices (scipy), every mode (LAPACK's own error in mode 1 reaches
    6e-12 at 12 elements)."""
    b = Bridge(**PAPER, elements=elements)
    k, m = b.stiffness.toarray(), b.mass.toarray()
    lapack_hz = np.sqrt(scipy.linalg.eigh(k, m, eigvals_only=True)) / (2 * np.pi)
    # the mesh has elements - 1 bending modes of each branch; the lower branch first
    np.testing.assert_allclose(lapack_hz[:elements - 1], hermite_beam_frequencies(PAPER, elements, elements - 1),
                               rtol=1e-10)


@pytest.mark.parametrize("elements", [40, 160, 300])
def test_generalized_eigenvalues_of_the_lowest_modes_to_rounding(elements):
    """The lowest of a spectrum 7·10⁷-2·10¹¹ wide (λ_max/λ_1 ~ elements⁴): within 2e-8 of
    the closed form at every mesh up to the dense limit (measured 1.9e-9 at 300
    elements; the standard reduction L⁻¹ K L⁻ᵀ of M = L Lᵀ, what scipy and the code
    before did, misses mode 1 by 8e-7 (numpy) and 2e-6 (scipy.linalg.eigh))."""
    b = Bridge(**PAPER, elements=elements)
    assert b.n_dof <= linalg.DENSE_LIMIT
    lam = linalg.eigvalsh_generalized(b.stiffness.toarray(), b.mass.toarray(), 10)
    np.testing.assert_allclose(np.sqrt(lam) / (2 * np.pi), hermite_beam_frequencies(PAPER, elements, 10), rtol=2e-8)
    np.testing.assert_allclose(b.frequencies(10), hermite_beam_frequencies(PAPER, elements, 10), rtol=2e-8)


def test_large_meshes_go_to_the_sparse_solver_as_accurately():
    b = Bridge(**PAPER, elements=400)
    assert b.n_dof > linalg.DENSE_LIMIT
    np.testing.assert_allclose(b.frequencies(10), hermite_beam_frequencies(PAPER, 400, 10), rtol=2e-8)


def test_singular_stiffness_falls_back_to_the_standard_reduction():
    """A free body (K singular: a rigid-body mode) has no inverted problem; the standard
    one gives its zero and the rest (scipy); M not positive definite is refused."""
    k = np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 2.0]])
    k[0, 0] = k[2, 2] = 1.0                            # a free-free chain of springs
    m = np.diag([1.0, 2.0, 3.0])
    ours = linalg.eigvalsh_generalized(k, m)
    np.testing.assert_allclose(ours, scipy.linalg.eigh(k, m, eigvals_only=True), rtol=1e-12, atol=1e-14)
    assert abs(ours[0]) < 1e-14
    np.testing.assert_allclose(linalg.eigvalsh_generalized(-k - 3.0 * m, m),     # indefinite
                               scipy.linalg.eigh(-k - 3.0 * m, m, eigvals_only=True), rtol=1e-12)
    with pytest.raises(np.linalg.LinAlgError):
        linalg.eigvalsh_generalized(k, -m)
