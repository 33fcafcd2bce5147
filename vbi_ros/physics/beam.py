"""Simply supported Euler-Bernoulli bridge with Hermitian cubic beam elements.

Conventions (see docs/conventions.md): SI units, x along the bridge from the left
support (x = 0) to the right one (x = L), vertical displacement w upward positive,
rotation theta = dw/dx.  Displacements are measured from the bridge's equilibrium
under its own weight, so gravity enters only through the vehicle.

Element degrees of freedom are [w_1, theta_1, w_2, theta_2]; nodes are numbered from
the left, node i having global DOFs (2i, 2i+1).  The two support deflections are
removed, leaving ``2 * elements`` free DOFs whose matrices have half-bandwidth 3.
These are the [m_b], [k_b], [c_b] and {N} of the paper's Eq. (22.2).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

__all__ = ["Bridge", "hermite_shape_functions", "analytical_frequencies", "BANDWIDTH"]

#: half-bandwidth of the assembled Hermitian beam matrices
BANDWIDTH = 3


def hermite_shape_functions(xi: np.ndarray | float, length: float):
    """Cubic Hermitian interpolation functions of a beam element and their x-derivatives.

    ``xi`` = s / l in [0, 1] is the local coordinate, ``length`` = l (m).  Returns three
    arrays of shape ``(..., 4)``: {N} (m/m for w-DOFs, m for theta-DOFs), {N'} = d{N}/dx
    (1/m, -) and {N''} = d²{N}/dx² (1/m², 1/m), ordered [w_1, theta_1, w_2, theta_2].
    w(s) = {N(s)}^T {q_b} within the element.
    """
    xi = np.asarray(xi, dtype=float)
    l = float(length)
    x2 = xi * xi
    x3 = x2 * xi
    n = np.stack([1 - 3 * x2 + 2 * x3, l * (xi - 2 * x2 + x3), 3 * x2 - 2 * x3, l * (x3 - x2)], axis=-1)
    d1 = np.stack([(6 * x2 - 6 * xi) / l, 1 - 4 * xi + 3 * x2, (6 * xi - 6 * x2) / l, 3 * x2 - 2 * xi], axis=-1)
    d2 = np.stack([(12 * xi - 6) / l**2, (6 * xi - 4) / l, (6 - 12 * xi) / l**2, (6 * xi - 2) / l], axis=-1)
    return n, d1, d2


def element_stiffness(ei: float, l: float) -> np.ndarray:
    """Euler-Bernoulli element stiffness [k_b] (N/m, N, N·m units by DOF)."""
    return ei / l**3 * np.array([
        [12, 6 * l, -12, 6 * l],
        [6 * l, 4 * l * l, -6 * l, 2 * l * l],
        [-12, -6 * l, 12, -6 * l],
        [6 * l, 2 * l * l, -6 * l, 4 * l * l]])


def element_mass(mbar: float, l: float) -> np.ndarray:
    """Consistent element mass [m_b] = mbar ∫ N N^T ds (kg, kg·m, kg·m²)."""
    return mbar * l / 420.0 * np.array([
        [156, 22 * l, 54, -13 * l],
        [22 * l, 4 * l * l, 13 * l, -3 * l * l],
        [54, 13 * l, 156, -22 * l],
        [-13 * l, -3 * l * l, -22 * l, 4 * l * l]])


def analytical_frequencies(length: float, elastic_modulus: float, second_moment_of_area: float,
                           mass_per_length: float, modes: int = 5) -> np.ndarray:
    """f_n = (n² π / 2L²) √(EI / m̄) in Hz, n = 1..modes (simply supported beam)."""
    n = np.arange(1, modes + 1)
    return n**2 * np.pi / (2 * length**2) * np.sqrt(elastic_modulus * second_moment_of_area / mass_per_length)


def _to_upper_banded(a: scipy.sparse.spmatrix, u: int) -> np.ndarray:
    """Symmetric sparse matrix -> LAPACK upper banded storage ab[u + i - j, j] = a[i, j]."""
    a = scipy.sparse.dia_matrix(a)
    n = a.shape[0]
    ab = np.zeros((u + 1, n))
    for k in range(u + 1):
        diag = a.diagonal(k)
        ab[u - k, k:] = diag
    return ab


@dataclass
class Bridge:
    """Finite element model of a simply supported bridge (Euler-Bernoulli beam).

    Parameters (SI): ``length`` L (m), ``elastic_modulus`` E (Pa),
    ``second_moment_of_area`` I (m⁴), ``mass_per_length`` m̄ (kg/m), ``elements``
    (number of equal Hermitian elements), ``damping_ratio`` ζ_b (Rayleigh damping
    C = a0 M + a1 K with ratio ζ_b on modes 1 and 2; 0 for none).
    """

    length: float
    elastic_modulus: float
    second_moment_of_area: float
    mass_per_length: float
    elements: int
    damping_ratio: float = 0.0
    mass: scipy.sparse.csr_matrix = field(init=False, repr=False)
    stiffness: scipy.sparse.csr_matrix = field(init=False, repr=False)

    def __post_init__(self) -> None:
        ne = int(self.elements)
        if ne < 1:
            raise ValueError("bridge needs at least one element")
        self.element_length = self.length / ne
        l = self.element_length
        ke = element_stiffness(self.elastic_modulus * self.second_moment_of_area, l)
        me = element_mass(self.mass_per_length, l)
        n_all = 2 * (ne + 1)
        # free-DOF numbering: support deflections (global DOFs 0 and 2*ne) removed
        constrained = np.array([0, 2 * ne])
        free = np.setdiff1d(np.arange(n_all), constrained)
        self.free_index = -np.ones(n_all, dtype=np.int64)
        self.free_index[free] = np.arange(free.size)
        self.n_dof = free.size
        rows, cols, kv, mv = [], [], [], []
        for e in range(ne):
            g = np.arange(2 * e, 2 * e + 4)
            rr, cc = np.meshgrid(g, g, indexing="ij")
            rows.append(rr.ravel())
            cols.append(cc.ravel())
            kv.append(ke.ravel())
            mv.append(me.ravel())
        rows = np.concatenate(rows)
        cols = np.concatenate(cols)
        shape = (n_all, n_all)
        k_all = scipy.sparse.coo_matrix((np.concatenate(kv), (rows, cols)), shape=shape).tocsr()
        m_all = scipy.sparse.coo_matrix((np.concatenate(mv), (rows, cols)), shape=shape).tocsr()
        self.stiffness = k_all[free][:, free].tocsr()
        self.mass = m_all[free][:, free].tocsr()
        self.mass_banded = _to_upper_banded(self.mass, BANDWIDTH)
        self.stiffness_banded = _to_upper_banded(self.stiffness, BANDWIDTH)
        self._omega = None
        self.rayleigh = (0.0, 0.0)
        if self.damping_ratio > 0.0:
            w1, w2 = 2 * np.pi * self.frequencies(2)
            z = self.damping_ratio
            self.rayleigh = (2 * z * w1 * w2 / (w1 + w2), 2 * z / (w1 + w2))

    # ------------------------------------------------------------------ modes
    @property
    def damping(self) -> scipy.sparse.csr_matrix:
        """Rayleigh damping matrix [c_b] = a0 [m_b] + a1 [k_b] (N·s/m)."""
        a0, a1 = self.rayleigh
        return (a0 * self.mass + a1 * self.stiffness).tocsr()

    def frequencies(self, modes: int = 5) -> np.ndarray:
        """First ``modes`` undamped natural frequencies of the FE model, Hz ascending.

        Solves K φ = ω² M φ (scipy: dense ``eigh`` for small models, shift-invert
        ``eigsh`` about 0 for large ones).
        """
        modes = int(modes)
        if self._omega is None or self._omega.size < modes:
            k = min(max(modes, 10), self.n_dof)
            if self.n_dof <= 600:
                w2 = scipy.linalg.eigh(self.stiffness.toarray(), self.mass.toarray(),
                                       eigvals_only=True, subset_by_index=[0, k - 1])
            else:
                w2 = scipy.sparse.linalg.eigsh(self.stiffness.tocsc(), k=k, M=self.mass.tocsc(),
                                               sigma=0.0, which="LM", return_eigenvectors=False)
            self._omega = np.sqrt(np.sort(np.abs(w2)))
        return self._omega[:modes] / (2 * np.pi)

    # ---------------------------------------------------------- interpolation
    def interpolation(self, x: float):
        """{N}, {N'}, {N''} of the bridge at position x (m), restricted to free DOFs.

        Returns ``(dofs, n, d1, d2)``: the free-DOF indices (at most 4, unique) of the
        element containing x and the matching entries of {N(x)}, {N'(x)}, {N''(x)}.
        Off the bridge (x < 0 or x > L) all four are empty: the wheel is on the rigid
        approach road and does not load the bridge.
        """
        if x < 0.0 or x > self.length:
            empty = np.zeros(0)
            return np.zeros(0, dtype=np.int64), empty, empty, empty
        e = min(int(x / self.element_length), self.elements - 1)
        xi = (x - e * self.element_length) / self.element_length
        n, d1, d2 = hermite_shape_functions(xi, self.element_length)
        idx = self.free_index[2 * e: 2 * e + 4]
        mask = idx >= 0
        return idx[mask], n[mask], d1[mask], d2[mask]

    def deflection_at(self, x: float, q: np.ndarray) -> float:
        """w(x) = {N(x)}^T {q_b} (m) for a free-DOF vector q."""
        dofs, n, _, _ = self.interpolation(x)
        return float(n @ q[dofs])
