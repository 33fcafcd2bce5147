"""Simply supported Euler-Bernoulli bridge with Hermitian cubic beam elements (model ``fe``).

Conventions (see docs/conventions.md): SI units, x along the bridge from the left
support (x = 0) to the right one (x = L), vertical displacement w upward positive,
rotation theta = dw/dx.  Displacements are measured from the bridge's equilibrium
under its own weight, so gravity enters only through the vehicle.

Element degrees of freedom are [w_1, theta_1, w_2, theta_2]; nodes are numbered from
the left, node i having global DOFs (2i, 2i+1).  The two support deflections are
removed, leaving ``2 * elements`` free DOFs whose matrices have half-bandwidth 3.
These are the [m_b], [k_b], [c_b] and {N} of the paper's Eq. (22.2).  The model
implements :class:`vbi_ros.physics.bridge.BridgeModel`.

The Hermitian beam is C1 only: {N''} is linear in each element and jumps at the nodes,
so everything fed by the curvature at the contact point (the v²{N''}ᵀ{q_b} term of the
axle's acceleration) carries a comb at multiples of the element-passing frequency
v/l_e.  :func:`automatic_elements` chooses a mesh that puts it above a band of interest
(docs/bridge-models.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .bridge import DamageZone, check_damage_zones, rigidity_segments
from .linalg import DENSE_LIMIT, eigh_generalized, eigvalsh_generalized, sparse_from_banded, symmetric_from_banded

if TYPE_CHECKING:  # pragma: no cover
    import scipy.sparse

__all__ = ["Bridge", "hermite_shape_functions", "analytical_frequencies", "BANDWIDTH", "rayleigh_coefficients",
           "automatic_elements", "passing_frequency", "ELEMENTS_PER_MODE", "MAX_ELEMENTS", "ACCURATE_ELEMENTS"]

#: half-bandwidth of the assembled Hermitian beam matrices
BANDWIDTH = 3


def hermite_shape_functions(xi: np.ndarray | float, length: float):
    """Cubic Hermitian interpolation functions of a beam element and their x-derivatives.

    ``xi`` = s / l in [0, 1] is the local coordinate, ``length`` = l (m; a scalar or an
    array broadcasting with ``xi``).  Returns three
    arrays of shape ``(..., 4)``: {N} (m/m for w-DOFs, m for theta-DOFs), {N'} = d{N}/dx
    (1/m, -) and {N''} = d²{N}/dx² (1/m², 1/m), ordered [w_1, theta_1, w_2, theta_2].
    w(s) = {N(s)}^T {q_b} within the element.
    """
    xi = np.asarray(xi, dtype=float)
    l = np.asarray(length, dtype=float)
    x2 = xi * xi
    x3 = x2 * xi
    shape = np.broadcast_shapes(xi.shape, l.shape) + (4,)
    n, d1, d2 = np.empty(shape), np.empty(shape), np.empty(shape)
    n[..., 0] = 1 - 3 * x2 + 2 * x3
    n[..., 1] = l * (xi - 2 * x2 + x3)
    n[..., 2] = 3 * x2 - 2 * x3
    n[..., 3] = l * (x3 - x2)
    d1[..., 0] = (6 * x2 - 6 * xi) / l
    d1[..., 1] = 1 - 4 * xi + 3 * x2
    d1[..., 2] = (6 * xi - 6 * x2) / l
    d1[..., 3] = 3 * x2 - 2 * xi
    d2[..., 0] = (12 * xi - 6) / l**2
    d2[..., 1] = (6 * xi - 4) / l
    d2[..., 2] = (6 - 12 * xi) / l**2
    d2[..., 3] = (6 * xi - 2) / l
    return n, d1, d2


def element_stiffness(ei, l):
    """Euler-Bernoulli element stiffness [k_b] (N/m, N, N·m units by DOF).

    ``ei`` EI (N·m²) and ``l`` (m) may be arrays of equal shape S: the result is (*S, 4, 4).
    """
    ei, l = np.asarray(ei, dtype=float), np.asarray(l, dtype=float)
    one = np.ones_like(l)
    k = ei / l**3 * np.array([
        [12 * one, 6 * l, -12 * one, 6 * l],
        [6 * l, 4 * l * l, -6 * l, 2 * l * l],
        [-12 * one, -6 * l, 12 * one, -6 * l],
        [6 * l, 2 * l * l, -6 * l, 4 * l * l]])
    return np.moveaxis(k, (0, 1), (-2, -1))


def element_mass(mbar, l):
    """Consistent element mass [m_b] = mbar ∫ N N^T ds (kg, kg·m, kg·m²); arrays as
    :func:`element_stiffness`."""
    mbar, l = np.asarray(mbar, dtype=float), np.asarray(l, dtype=float)
    one = np.ones_like(l)
    m = mbar * l / 420.0 * np.array([
        [156 * one, 22 * l, 54 * one, -13 * l],
        [22 * l, 4 * l * l, 13 * l, -3 * l * l],
        [54 * one, 13 * l, 156 * one, -22 * l],
        [-13 * l, -3 * l * l, -22 * l, 4 * l * l]])
    return np.moveaxis(m, (0, 1), (-2, -1))


def analytical_frequencies(length: float, elastic_modulus: float, second_moment_of_area: float,
                           mass_per_length: float, modes: int = 5) -> np.ndarray:
    """f_n = (n² π / 2L²) √(EI / m̄) in Hz, n = 1..modes (simply supported beam)."""
    n = np.arange(1, modes + 1)
    return n**2 * np.pi / (2 * length**2) * np.sqrt(elastic_modulus * second_moment_of_area / mass_per_length)


def rayleigh_coefficients(omega_i: float, omega_j: float, zeta: float) -> tuple[float, float]:
    """(a_M, a_K) of C = a_M M + a_K K giving damping ratio ζ at ω_i and ω_j (rad/s):
    ζ(ω) = a_M/(2ω) + a_K ω/2, so a_M = 2ζ ω_i ω_j/(ω_i + ω_j), a_K = 2ζ/(ω_i + ω_j)."""
    return 2 * zeta * omega_i * omega_j / (omega_i + omega_j), 2 * zeta / (omega_i + omega_j)


#: elements per half-wave of the highest mode in the band in an automatic mesh (the
#: Hermitian beam's frequency error is then ~2e-5: 40 elements give f_5 to 0.002 %)
ELEMENTS_PER_MODE = 8
#: largest mesh (the ``bridge.elements`` parameter's range)
MAX_ELEMENTS = 20000
#: largest mesh that stays accurate in double precision, and the cap of an automatic one.
#: The Hermitian beam's condition number grows like elements⁴; every Cholesky solve leaves
#: round-off of that size in the stiff modes, which average-acceleration Newmark never
#: damps, and the wheel rides on them: against the converged modal bridge (undamped,
#: smooth road, 20-45 m spans) body acceleration is off by ≤ 7e-4 of its peak at 1000
#: elements, 2e-3 at 1500, 1-2e-2 at 2500 (docs/bridge-models.md)
ACCURATE_ELEMENTS = 1000


def passing_frequency(length: float, elements: int, speed: float) -> float:
    """Element-passing frequency v/l_e = v·elements/L (Hz) of a uniform mesh."""
    return speed * elements / length


def automatic_elements(length: float, speed: float, band: float, first_frequency: float,
                       min_modes: int = 5) -> int:
    """The mesh of ``bridge.elements: 0``: the element-passing comb k·v/l_e above ``band``.

    The curvature {N''} jumps at every node, so the contact response carries a comb at
    k·v/l_e, k = 1, 2, ...; with v/l_e ≥ f_band all of it lies above the band [0, f_band]:
    elements ≥ L·f_band/v.  At least ELEMENTS_PER_MODE elements per half-wave of every
    mode below f_band (mode n of the uniform beam is at n² f_1) and of the first
    ``min_modes``, so the mesh also resolves the modes in the band.  At most
    ACCURATE_ELEMENTS: a slow vehicle on a long span then keeps part of the comb in the
    band (the caller warns; the modal bridge has none).
    """
    cap = float(ACCURATE_ELEMENTS)
    with np.errstate(all="ignore"):     # a speed of 1e-300 m/s is legal: no overflow
        comb = min(cap, length * band / speed * (1.0 - 1e-12))
        modes = min(cap, math.sqrt(band / first_frequency)) if first_frequency > 0 else cap
    comb = math.ceil(comb) if math.isfinite(comb) else ACCURATE_ELEMENTS
    per_mode = ELEMENTS_PER_MODE * max(int(min_modes), int(math.floor(modes)))
    return int(min(ACCURATE_ELEMENTS, max(comb, per_mode)))


#: (row, column) within an element of the entries of its upper triangle
_UPPER_ROWS, _UPPER_COLS = (np.array(a) for a in zip(*[(a, b) for a in range(4) for b in range(a, 4)]))


def _assemble_upper_banded(elements: np.ndarray, dofs: np.ndarray, n: int) -> np.ndarray:
    """Assemble element matrices into LAPACK upper banded storage ab[u + i - j, j] = A[i, j].

    ``elements`` (ne, 4, 4) symmetric element matrices, ``dofs`` (ne, 4) the free index of
    each element DOF (-1: constrained, dropped; increasing along the element), ``n`` the
    number of free DOFs; u = BANDWIDTH.  The contributions of the (at most two) elements
    meeting at a DOF are summed (np.bincount), as a sparse COO assembly sums duplicates.
    """
    rows = dofs[:, _UPPER_ROWS].ravel()
    cols = dofs[:, _UPPER_COLS].ravel()
    keep = (rows >= 0) & (cols >= 0)
    flat = (BANDWIDTH + rows[keep] - cols[keep]) * n + cols[keep]
    values = elements[:, _UPPER_ROWS, _UPPER_COLS].ravel()[keep]
    return np.bincount(flat, weights=values, minlength=(BANDWIDTH + 1) * n).reshape(BANDWIDTH + 1, n)


#: meshes whose modal basis a process keeps (:meth:`Bridge.modal_basis`)
MODAL_BASES_KEPT = 8
_MODAL_BASES: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


@dataclass
class Bridge:
    """Finite element model of a simply supported bridge (Euler-Bernoulli beam), model "fe".

    Parameters (SI): ``length`` L (m), ``elastic_modulus`` E (Pa),
    ``second_moment_of_area`` I (m⁴), ``mass_per_length`` m̄ (kg/m), ``elements``
    (number of equal Hermitian elements, l_e = L/elements), ``damping_ratio`` ζ_b (Rayleigh
    damping C = a_M M + a_K K with ratio ζ_b on the two modes ``damping_modes``, 1-based,
    of the model itself; 0 for none), ``damage``:
    :class:`~vbi_ros.physics.bridge.DamageZone` stretches of reduced EI.

    With damage the mesh conforms to the zones: every stretch of constant EI is divided
    into equal elements no longer than l_e (so there are a few more than ``elements``,
    ``n_elements`` in all, and every element has one EI).  A zone edge inside an element
    would leave a cubic trying to bend at two rigidities: the frequency error is then
    O(l_e) instead of O(l_e⁴) (5 % at 40 elements for 90 % loss over 0.5 m).
    """

    length: float
    elastic_modulus: float
    second_moment_of_area: float
    mass_per_length: float
    elements: int
    damping_ratio: float = 0.0
    damping_modes: tuple[int, int] = (1, 2)
    damage: tuple[DamageZone, ...] = ()

    model = "fe"
    bandwidth = BANDWIDTH
    #: the compiled step evaluates the Hermitian shapes at its contact points (BridgeModel)
    hermite_elements = True
    contact_width = 4

    def __post_init__(self) -> None:
        ne = int(self.elements)
        if ne < 1:
            raise ValueError("bridge needs at least one element")
        self.damage = tuple(self.damage)
        check_damage_zones(self.damage, self.length)
        i, j = (int(m) for m in self.damping_modes)
        if i < 1 or j < 1 or i == j:
            raise ValueError(f"damping_modes must be two distinct modes >= 1, got {self.damping_modes}")
        self.damping_modes = (i, j)
        self.element_length = self.length / ne          # nominal (the longest) element
        segments = rigidity_segments(self.length, self.damage)
        nodes, factors = [np.zeros(1)], []
        for x0, x1, f in segments:
            # no damage: exactly the uniform mesh; else equal elements of at most l_e per stretch
            count = ne if len(segments) == 1 else max(1, math.ceil((x1 - x0) / self.element_length * (1 - 1e-12)))
            nodes.append(np.linspace(x0, x1, count + 1)[1:])
            factors += [f] * count
        self.uniform = len(segments) == 1
        self.nodes = np.concatenate(nodes)
        self.element_lengths = np.diff(self.nodes)
        self.rigidity_factors = np.array(factors)
        ne = self.n_elements = self.element_lengths.size
        ei = self.elastic_modulus * self.second_moment_of_area
        if self.uniform:
            ke = np.broadcast_to(element_stiffness(ei, self.element_length), (ne, 4, 4))
            me = np.broadcast_to(element_mass(self.mass_per_length, self.element_length), (ne, 4, 4))
        else:
            ke = element_stiffness(ei * self.rigidity_factors, self.element_lengths)
            me = element_mass(self.mass_per_length * np.ones(ne), self.element_lengths)
        n_all = 2 * (ne + 1)
        # free-DOF numbering: support deflections (global DOFs 0 and 2*ne) removed
        constrained = np.array([0, 2 * ne])
        is_free = np.ones(n_all, dtype=bool)
        is_free[constrained] = False
        self.free_index = -np.ones(n_all, dtype=np.int64)
        self.n_dof = int(np.count_nonzero(is_free))
        self.free_index[is_free] = np.arange(self.n_dof)
        g = 2 * np.arange(ne)[:, None] + np.arange(4)            # (ne, 4) global DOFs
        # banded storage assembled directly (what the stepper uses); the sparse matrices
        # are made from it on demand (mass, stiffness)
        self.mass_banded = _assemble_upper_banded(me, self.free_index[g], self.n_dof)
        self.stiffness_banded = _assemble_upper_banded(ke, self.free_index[g], self.n_dof)
        self._sparse = {}
        self._omega = None
        self.rayleigh = (0.0, 0.0)
        if self.damping_ratio > 0.0:
            top = max(i, j)
            if top > self.n_dof:
                raise ValueError(f"damping_modes {self.damping_modes}: the model has {self.n_dof} modes")
            w = 2 * np.pi * self.frequencies(top)
            self.rayleigh = rayleigh_coefficients(w[i - 1], w[j - 1], self.damping_ratio)
        # [c_b] = a_M [m_b] + a_K [k_b], no explicit part (BridgeModel)
        self.damping_mass_factor, self.damping_stiffness_factor = (float(c) for c in self.rayleigh)
        self.damping_banded = np.zeros_like(self.mass_banded)

    # ------------------------------------------------------------------ matrices
    @property
    def mass(self) -> scipy.sparse.csr_matrix:
        """Consistent mass matrix [m_b] of the free DOFs (kg, kg·m, kg·m²), sparse."""
        if "mass" not in self._sparse:
            self._sparse["mass"] = sparse_from_banded(self.mass_banded)
        return self._sparse["mass"]

    @property
    def stiffness(self) -> scipy.sparse.csr_matrix:
        """Stiffness matrix [k_b] of the free DOFs (N/m, N, N·m), sparse."""
        if "stiffness" not in self._sparse:
            self._sparse["stiffness"] = sparse_from_banded(self.stiffness_banded)
        return self._sparse["stiffness"]

    # ------------------------------------------------------------------ modes
    @property
    def damping(self) -> scipy.sparse.csr_matrix:
        """Rayleigh damping matrix [c_b] = a_M [m_b] + a_K [k_b] (N·s/m)."""
        a0, a1 = self.rayleigh
        return (a0 * self.mass + a1 * self.stiffness).tocsr()

    def frequencies(self, modes: int = 5) -> np.ndarray:
        """First ``modes`` undamped natural frequencies of the FE model, Hz ascending.

        Solves K φ = ω² M φ (dense for small models, :func:`.linalg.eigvalsh_generalized`;
        scipy's shift-invert ``eigsh`` about 0 for large ones).
        """
        modes = min(int(modes), self.n_dof)
        if self._omega is None or self._omega.size < modes:
            k = min(max(modes, 10), self.n_dof)
            if self.n_dof <= DENSE_LIMIT:
                w2 = eigvalsh_generalized(symmetric_from_banded(self.stiffness_banded),
                                          symmetric_from_banded(self.mass_banded), k)
            else:
                import scipy.sparse.linalg

                w2 = scipy.sparse.linalg.eigsh(self.stiffness.tocsc(), k=k, M=self.mass.tocsc(),
                                               sigma=0.0, which="LM", return_eigenvectors=False)
            self._omega = np.sqrt(np.sort(np.abs(w2)))
        return self._omega[:modes] / (2 * np.pi)

    def modal_basis(self) -> tuple[np.ndarray, np.ndarray]:
        """Every mode of the mesh, [k_b] φ = λ [m_b] φ: ``(lam, phi)``, λ (rad²/s²,
        ascending, shape (n,)) and Φ (n, n), columns M-orthonormal (Φᵀ[m_b]Φ = I).

        The pairs of :func:`~.linalg.eigh_generalized` (the inverted problem: the lowest
        modes accurate to ε, the highest to ε·λ/λ₁, up to 4·10⁻⁹ of λ and of Φᵀ[m_b]Φ = I
        for the paper mesh) are refined by the bending energy, which carries no such
        cancellation: with the curvatures κ = {N''}ᵀΦ at the two Gauss points of every
        element (exact for the elements' linear κ),

            A = Σ_g EI_e (l_e/2) κ_gᵀκ_g = Φᵀ[k_b]Φ,   B = Φᵀ[m_b]Φ,   λ_i = A_ii / B_ii,
            φ_i ← φ_i + Σ_(j≠i) φ_j (λ_i B_ji − A_ji)/(λ_j − λ_i) + φ_i (1 − B_ii)/2

        (first-order perturbation, which also restores Φᵀ[m_b]Φ = I to first order; a
        correction above 10⁻⁶, a nearly degenerate pair, is left out).  The refined λ are
        within 10⁻¹² of the Rayleigh quotients in extended precision, and the modes mix
        in others by < 10⁻¹³ (test_beam).  Over the paper crossing of a moving force a
        Newmark run in these modes stays within 3·10⁻¹¹ of the exact discrete solution
        (extended precision), the banded nodal run within 1.1·10⁻¹⁰ (its K̂ = K + (4/Δt²)M
        is rounded as it is formed), a run in the modes of the standard reduction
        L⁻¹KL⁻ᵀ (M = LLᵀ, LAPACK ``dsygv``) within 3·10⁻⁹ (docs/performance.md).

        A process keeps the bases of its last :data:`MODAL_BASES_KEPT` meshes (keyed by
        their matrices; the arrays are read-only): every later crossing of a mesh, a
        campaign's passes or a node's, reuses its basis (1-2 ms for the paper mesh).
        """
        key = (self.mass_banded.tobytes(), self.stiffness_banded.tobytes(), self.element_lengths.tobytes(),
               self.rigidity_factors.tobytes(), self.elastic_modulus * self.second_moment_of_area)
        pair = _MODAL_BASES.get(key)
        if pair is None:
            pair = self._refined_modes()
            for a in pair:
                a.flags.writeable = False
            if len(_MODAL_BASES) >= MODAL_BASES_KEPT:
                _MODAL_BASES.pop(next(iter(_MODAL_BASES)))
            _MODAL_BASES[key] = pair
        return pair

    def _refined_modes(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`modal_basis`, computed."""
        mass = symmetric_from_banded(self.mass_banded)
        _, phi = eigh_generalized(symmetric_from_banded(self.stiffness_banded), mass)
        curvature, weight = self._curvature_operator()
        kappa = curvature @ phi
        a = kappa.T @ (weight[:, None] * kappa)
        b = phi.T @ (mass @ phi)
        lam = np.diag(a) / np.diag(b)
        gap = lam[None, :] - lam[:, None]                 # gap[i, j] = λ_j − λ_i
        np.fill_diagonal(gap, 1.0)
        correction = (b * lam[None, :] - a) / gap.T       # [j, i]: mode j's share in mode i
        correction[np.abs(correction) > 1e-6] = 0.0
        np.fill_diagonal(correction, 0.5 * (1.0 - np.diag(b)))
        phi = phi + phi @ correction
        order = np.argsort(lam)
        return lam[order], phi[:, order]

    def _curvature_operator(self) -> tuple[np.ndarray, np.ndarray]:
        """(D, w): the curvature w'' = D q at the two Gauss points of every element (rows
        2e, 2e + 1; D dense (2·n_elements, n_dof), 1/m² and 1/m by DOF) and the energy
        weights w = EI_e l_e / 2 (N m³), so that Dᵀ diag(w) D = [k_b]."""
        ne = self.n_elements
        ei = self.elastic_modulus * self.second_moment_of_area * self.rigidity_factors
        op = np.zeros((2 * ne, self.n_dof + 1))           # the last column takes the supports
        dofs = self.free_index[2 * np.arange(ne)[:, None] + np.arange(4)]     # (ne, 4), −1 at supports
        for g, xi in enumerate((0.5 - 0.5 / math.sqrt(3.0), 0.5 + 0.5 / math.sqrt(3.0))):
            _, _, second = hermite_shape_functions(np.full(ne, xi), self.element_lengths)
            op[2 * np.arange(ne)[:, None] + g, dofs] = second     # distinct DOFs within an element
        return op[:, :-1], np.repeat(ei * self.element_lengths / 2.0, 2)

    def damping_ratios(self, modes: int = 5) -> np.ndarray:
        """Damping ratio of each of the first ``modes`` modes: ζ_n = a_M/(2ω_n) + a_K ω_n/2."""
        w = 2 * np.pi * self.frequencies(modes)
        a0, a1 = self.rayleigh
        return a0 / (2 * w) + a1 * w / 2

    # ---------------------------------------------------------- interpolation
    def contact_shapes(self, x: np.ndarray):
        """{N}, {N'}, {N''} at deck positions ``x`` (m) on their element's 4 DOFs.

        Returns ``(dofs, N, N1, N2)``, each of shape ``(len(x), 4)``; constrained DOFs
        and positions off the bridge point at the ground index ``n_dof`` with zero weight
        (:class:`~vbi_ros.physics.bridge.BridgeModel`).  A node belongs to the element on
        its right (the last node to the last element).
        """
        from ._fast import hermite_contact_shapes

        x = np.ascontiguousarray(x, dtype=float).ravel()
        shape = (x.size, 4)
        idx = np.empty(shape, dtype=np.int64)
        N, N1, N2 = np.empty(shape), np.empty(shape), np.empty(shape)
        hermite_contact_shapes(x, float(self.length), float(self.element_length) if self.uniform else 0.0,
                               self.nodes, self.free_index, self.n_dof, idx, N, N1, N2)
        return idx, N, N1, N2

    def _locate(self, x: np.ndarray):
        """Element index, local coordinate ξ in [0, 1] and element length of positions x
        (a node belongs to the element on its right; the last node to the last element)."""
        last = self.n_elements - 1
        if self.uniform:
            l = self.element_length
            e = np.clip((x / l).astype(np.int64), 0, last)
            return e, np.clip((x - e * l) / l, 0.0, 1.0), l
        e = np.clip(np.searchsorted(self.nodes, x, side="right") - 1, 0, last)
        l = self.element_lengths[e]
        return e, np.clip((x - self.nodes[e]) / l, 0.0, 1.0), l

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
        if self.uniform:   # the same arithmetic as contact_shapes, for one position
            e = min(int(x / self.element_length), self.elements - 1)
            xi = (x - e * self.element_length) / self.element_length
            l = self.element_length
        else:
            ea, xia, la = self._locate(np.array([float(x)]))
            e, xi, l = int(ea[0]), float(xia[0]), float(la[0])
        n, d1, d2 = hermite_shape_functions(xi, l)
        idx = self.free_index[2 * e: 2 * e + 4]
        mask = idx >= 0
        return idx[mask], n[mask], d1[mask], d2[mask]

    def deflection_at(self, x: float, q: np.ndarray) -> float:
        """w(x) = {N(x)}^T {q_b} (m) for a free-DOF vector q."""
        dofs, n, _, _ = self.interpolation(x)
        return float(n @ q[dofs])
