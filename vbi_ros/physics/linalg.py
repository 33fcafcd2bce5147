"""Symmetric positive definite matrices of the bridge models: banded Cholesky factor,
its solve, and the generalized eigenvalues K φ = λ M φ (plain numpy for small models).

Banded matrices are in LAPACK *upper* storage, ``ab[u + i - j, j] = A[i, j]`` for
j - u <= i <= j, shape (u + 1, n) (``BridgeModel.mass_banded`` and the like).

Up to :data:`DENSE_LIMIT` rows the work is done on the dense matrix with numpy's LAPACK
(``numpy.linalg.cholesky``, ``solve``, ``eigvalsh``): for the few hundred DOFs of a
typical bridge that takes well under a millisecond, and a run with the prebuilt kernels
(:mod:`._prebuilt`), which needs nothing else from scipy, does not pay the 0.2-0.3 s of
importing ``scipy.linalg``.  Larger matrices go to scipy's banded LAPACK (``dpbtrf``,
``dpbtrs``), imported then.  Both give the factor and the solutions to rounding (the
Cholesky factor of a banded matrix has the same band; its entries outside it are exact
zeros in either).
"""
from __future__ import annotations

import numpy as np

__all__ = ["DENSE_LIMIT", "symmetric_from_banded", "sparse_from_banded", "cholesky_banded", "cho_solve_banded",
           "eigvalsh_generalized", "eigh_generalized"]

#: rows up to which dense numpy is used (a dense matrix of 600 rows is 2.9 MB)
DENSE_LIMIT = 600


def symmetric_from_banded(ab: np.ndarray) -> np.ndarray:
    """The dense symmetric matrix A (n, n) of upper banded storage ``ab`` (u + 1, n)."""
    u, n = ab.shape[0] - 1, ab.shape[1]
    a = np.zeros((n, n))
    for d in range(min(u, n - 1) + 1):        # diagonal d: A[j - d, j] = ab[u - d, j]
        i = np.arange(n - d)
        a[i, i + d] = ab[u - d, d:]
        a[i + d, i] = ab[u - d, d:]
    return a


def sparse_from_banded(ab: np.ndarray):
    """The symmetric matrix of upper banded storage ``ab`` as a scipy.sparse CSR matrix
    (scipy imported here: only the dense reference path and large models ask for one)."""
    import scipy.sparse

    u, n = ab.shape[0] - 1, ab.shape[1]
    offsets = list(range(min(u, n - 1) + 1))      # a one-element beam has fewer diagonals
    diagonals = [ab[u - k, k:] for k in offsets]
    diagonals += diagonals[1:]
    offsets += [-k for k in offsets[1:]]
    return scipy.sparse.diags(diagonals, offsets, shape=(n, n), format="csr")


def cholesky_banded(ab: np.ndarray) -> np.ndarray:
    """The upper factor U of A = UᵀU in the same banded storage as ``ab`` (LAPACK
    ``dpbtrf``); raises ``numpy.linalg.LinAlgError`` if A is not positive definite."""
    ab = np.asarray(ab, dtype=float)
    u, n = ab.shape[0] - 1, ab.shape[1]
    if n > DENSE_LIMIT:
        from scipy.linalg import lapack

        factor, info = lapack.dpbtrf(ab)
        if info != 0:
            raise np.linalg.LinAlgError(f"matrix not positive definite (leading minor {info})")
        return factor
    upper = np.linalg.cholesky(symmetric_from_banded(ab)).T
    factor = np.zeros_like(ab)
    for d in range(min(u, n - 1) + 1):
        factor[u - d, d:] = np.diagonal(upper, d)
    return factor


def cho_solve_banded(factor: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with UᵀU x = b for the factor of :func:`cholesky_banded` (LAPACK ``dpbtrs``);
    ``b`` (n,) or (n, k), a new array of the same shape."""
    factor = np.asarray(factor, dtype=float)
    b = np.asarray(b, dtype=float)
    if factor.shape[1] > DENSE_LIMIT:
        from scipy.linalg import lapack

        x, info = lapack.dpbtrs(factor, b)
        if info != 0:  # pragma: no cover - only for malformed arguments
            raise ValueError(f"dpbtrs: illegal argument {-info}")
        return x
    upper = np.triu(symmetric_from_banded(factor))
    return np.linalg.solve(upper, np.linalg.solve(upper.T, b))


def eigvalsh_generalized(stiffness: np.ndarray, mass: np.ndarray, count: int | None = None) -> np.ndarray:
    """The smallest ``count`` (all if None) eigenvalues λ of K φ = λ M φ, ascending, for
    dense symmetric K and positive definite M.

    A symmetric eigensolver's error is ~ε‖A‖ in every eigenvalue, so the standard
    problem L⁻¹ K L⁻ᵀ of M = L Lᵀ (what LAPACK ``dsygv`` does) gives the lowest modes,
    the ones that matter, a relative error ε λ_max/λ that grows as elements⁴
    (8·10⁻⁷ for mode 1 of a 300-element beam, whose discretisation error is 8·10⁻¹²).  When K is
    positive definite too (a supported bridge, a vehicle on tyres) the inverted problem
    M φ = μ K φ, μ = 1/λ, is solved instead (K = L Lᵀ, eigenvalues of L⁻¹ M L⁻ᵀ): the
    lowest modes are its largest μ, accurate to ε relative.  Otherwise (K singular or
    indefinite) the standard problem.  Raises ``numpy.linalg.LinAlgError`` if M is not
    positive definite."""
    stiffness = np.asarray(stiffness, dtype=float)
    mass = np.asarray(mass, dtype=float)
    try:
        inverse = _eigvalsh_reduced(mass, np.linalg.cholesky(stiffness))[::-1]     # μ descending
    except np.linalg.LinAlgError:
        inverse = None
    if inverse is not None and inverse[-1] > 0.0:
        values = 1.0 / inverse
    else:
        values = _eigvalsh_reduced(stiffness, np.linalg.cholesky(mass))
    return values if count is None else values[:count]


def eigh_generalized(stiffness: np.ndarray, mass: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every eigenpair of K φ = λ M φ for dense symmetric positive definite K and M:
    (λ ascending (n,), Φ (n, n) with φᵢᵀMφᵢ = 1), by the inverted problem of
    :func:`eigvalsh_generalized` (K = L Lᵀ, M φ = μ K φ, the eigenvectors y of L⁻¹ M L⁻ᵀ,
    φ = L⁻ᵀy/√μ): the lowest modes come accurate to ε relative, where the standard
    problem gives them ε λ_max/λ (and mixes the others into them as much); the highest
    modes carry that error instead.  Raises ``numpy.linalg.LinAlgError`` if K is not
    positive definite."""
    inverse = np.linalg.inv(np.linalg.cholesky(np.asarray(stiffness, dtype=float)))
    reduced = inverse @ np.asarray(mass, dtype=float) @ inverse.T
    mu, vectors = np.linalg.eigh(0.5 * (reduced + reduced.T))
    mu, vectors = mu[::-1], vectors[:, ::-1]
    return 1.0 / mu, (inverse.T @ vectors) / np.sqrt(mu)


def _eigvalsh_reduced(a: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """Eigenvalues (ascending) of L⁻¹ A L⁻ᵀ for lower-triangular ``lower`` = L."""
    half = np.linalg.solve(lower, a)                        # L⁻¹ A
    reduced = np.linalg.solve(lower, half.T)                # L⁻¹ A L⁻ᵀ
    return np.linalg.eigvalsh(0.5 * (reduced + reduced.T))
