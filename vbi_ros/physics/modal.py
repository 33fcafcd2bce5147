"""Simply supported Euler-Bernoulli bridge in modal coordinates (model ``modal``).

The deck deflection is w(x, t) = Σ_n φ_n(x) Y_n(t) over the first ``modes`` natural modes;
the Y_n (m) are the bridge's DOFs.  Undamaged, φ_n(x) = sin(nπx/L) and ω_n = (nπ/L)²√(EI/m̄)
exactly.  Mass, stiffness and damping are diagonal: m̄L/2, (m̄L/2)ω_n² and (m̄L/2)·2ζω_n,
with the same damping ratio ζ on every mode (``damping_ratio``).  The shapes are C∞, so
the contact response has no element-passing comb, and a step costs O(modes).  The model
implements :class:`vbi_ros.physics.bridge.BridgeModel` (bandwidth 0, every mode acts at
every point).

**Damage.**  With EI(x) = f(x) EI₀ piecewise constant, the modes are found by Rayleigh-Ritz
on basis functions ψ_i whose bending moment is a sine:

    EI(x) ψ_i''(x) = −EI₀ k_i² sin(k_i x),   k_i = iπ/L,   ψ_i(0) = ψ_i(L) = 0,

i.e. ψ_i = sin(k_i x)/f + a_s + b_s x on each stretch s of constant EI, with a_s, b_s making
ψ_i and ψ_i' continuous.  The true mode's moment EI w'' is smooth (its curvature jumps where
EI does), so it is a fast-converging sine series and so are the modes in this basis
(frequency error ~1e-8 with 4 basis functions per mode; a plain sine basis converges like
1/basis, 0.2 % at 800 functions for 90 % loss over 0.5 m).  Undamaged, ψ_i = sin(k_i x).
K_ij = ∫ EI ψ_i'' ψ_j'' dx and M_ij = m̄ ∫ ψ_i ψ_j dx are integrated by Gauss-Legendre
quadrature (exact to round-off: the integrands are smooth on each stretch), then
K V = M V Ω² is solved (``scipy.linalg.eigh``).  φ_n = Σ_i V_in ψ_i.

**Normalisation** (docs/conventions.md, "Modal coordinates"): m̄ ∫ φ_n² dx = m̄L/2, the
sine's value, and φ_n'(0) > 0, so Y_n is the amplitude (m) of an equivalent sine and the
undamaged case is exactly the sine series.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .bridge import DamageZone, check_damage_zones, rigidity_segments
from .linalg import sparse_from_banded

if TYPE_CHECKING:  # pragma: no cover
    import scipy.sparse

__all__ = ["ModalBridge", "BASIS_PER_MODE", "MIN_BASIS", "MAX_MODES"]

#: Ritz basis functions per retained mode for a damaged bridge (and at least MIN_BASIS)
BASIS_PER_MODE = 4
MIN_BASIS = 20
#: most modes a modal bridge may keep (the ``bridge.modes`` parameter's range)
MAX_MODES = 200
#: Gauss-Legendre points per quadrature interval; intervals are at most L/(2·basis) long
_GAUSS_POINTS = 8


@dataclass
class ModalBridge:
    """Simply supported Euler-Bernoulli bridge of ``modes`` analytic modes (SI units).

    ``length`` L (m), ``elastic_modulus`` E (Pa), ``second_moment_of_area`` I (m⁴),
    ``mass_per_length`` m̄ (kg/m), ``modes`` kept, ``damping_ratio`` ζ on every mode,
    ``damage``: :class:`~vbi_ros.physics.bridge.DamageZone` stretches of reduced EI.
    """

    length: float
    elastic_modulus: float
    second_moment_of_area: float
    mass_per_length: float
    modes: int = 10
    damping_ratio: float = 0.0
    damage: tuple[DamageZone, ...] = ()

    model = "modal"
    bandwidth = 0

    def __post_init__(self) -> None:
        n = int(self.modes)
        if not 1 <= n <= MAX_MODES:
            raise ValueError(f"modes must be in [1, {MAX_MODES}], got {self.modes}")
        self.modes = n
        self.damage = tuple(self.damage)
        check_damage_zones(self.damage, self.length)
        self.n_dof = self.contact_width = n
        L = float(self.length)
        ei = self.elastic_modulus * self.second_moment_of_area
        self.modal_mass = self.mass_per_length * L / 2.0
        self._segments = rigidity_segments(L, self.damage)
        #: the modes are sin(iπx/L) (undamaged): the compiled step evaluates them itself
        self.sine_modes = len(self._segments) == 1
        if self.sine_modes:                   # undamaged: the sine modes, exactly
            self.basis = n
            self._k = np.arange(1, n + 1) * np.pi / L
            self.omega = self._k**2 * math.sqrt(ei / self.mass_per_length)
            self._coefficients = None
            self._line = None
        else:
            self.basis = max(BASIS_PER_MODE * n, MIN_BASIS)
            self._k = np.arange(1, self.basis + 1) * np.pi / L
            self._line = self._linear_parts()
            self.omega, self._coefficients = self._ritz(ei)
        m = self.modal_mass
        ones = np.ones(n)
        self.mass_banded = (m * ones)[None, :]
        self.stiffness_banded = (m * self.omega**2)[None, :]
        self.damping_banded = (m * 2.0 * self.damping_ratio * self.omega)[None, :]
        self.damping_mass_factor = self.damping_stiffness_factor = 0.0

    # --------------------------------------------------------------- Rayleigh-Ritz
    def _linear_parts(self) -> np.ndarray:
        """(stretches, 2, basis): a_s, b_s of ψ_i = sin(k_i x)/f_s + a_s + b_s x."""
        seg = self._segments
        k = self._k
        out = np.zeros((len(seg), 2, k.size))
        for s in range(len(seg) - 1):
            xb = seg[s][1]
            jump = 1.0 / seg[s][2] - 1.0 / seg[s + 1][2]
            a, b = out[s]
            b_next = b + k * np.cos(k * xb) * jump               # ψ' continuous at xb
            out[s + 1, 0] = a + (b - b_next) * xb + np.sin(k * xb) * jump   # ψ continuous
            out[s + 1, 1] = b_next
        # ψ(0) = a_0 = 0 and ψ(L) = 0: add b x (continuous) with b = -ψ(L)/L
        at_end = out[-1, 0] + out[-1, 1] * self.length              # sin(k_i L) = 0
        out[:, 1] -= at_end / self.length
        return out

    def _basis(self, x: np.ndarray):
        """ψ_i, ψ_i', ψ_i'' at positions x (m): arrays (len(x), basis)."""
        from ._fast import sine_multiples

        k = self._k
        sin = np.empty((x.size, k.size))
        cos = np.empty((x.size, k.size))
        sine_multiples(np.ascontiguousarray(x, dtype=float) * (math.pi / self.length), sin, cos)   # sin(k_i x)
        if self._line is None:
            return sin, cos * k, -sin * k**2
        cuts = np.array([s[1] for s in self._segments[:-1]])
        s = np.searchsorted(cuts, x, side="right")
        inv_f = 1.0 / np.array([seg[2] for seg in self._segments])[s][:, None]
        a, b = self._line[s, 0], self._line[s, 1]
        return sin * inv_f + a + b * x[:, None], cos * (k * inv_f) + b, -sin * (k**2 * inv_f)

    def _ritz(self, ei: float):
        """Circular frequencies (rad/s) and coefficients V (basis, modes) of the damaged
        beam's first ``modes`` modes, normalised as in the module docstring."""
        nb = self.basis
        xg, wg = np.polynomial.legendre.leggauss(_GAUSS_POINTS)
        kk = np.zeros((nb, nb))
        mm = np.zeros((nb, nb))
        for x0, x1, f in self._segments:
            pieces = max(1, math.ceil((x1 - x0) * 2 * nb / self.length))
            edges = np.linspace(x0, x1, pieces + 1)
            half = 0.5 * np.diff(edges)[:, None]
            x = ((edges[:-1, None] + half) + half * xg).ravel()
            w = (half * wg).ravel()
            psi, _, d2 = self._basis(x)
            mm += self.mass_per_length * (psi * w[:, None]).T @ psi
            kk += ei * f * (d2 * w[:, None]).T @ d2
        import scipy.linalg  # here: the undamaged bridge needs no scipy (physics/linalg.py)

        w2, v = scipy.linalg.eigh(kk, mm, subset_by_index=[0, self.modes - 1])
        # eigh gives Vᵀ M V = I; scale to m̄ ∫ φ² = m̄L/2 and make φ'(0) = Σ V_i ψ_i'(0) > 0
        v *= math.sqrt(self.modal_mass)
        _, d1, _ = self._basis(np.zeros(1))
        v *= np.where(d1[0] @ v < 0.0, -1.0, 1.0)
        return np.sqrt(w2), v

    # ------------------------------------------------------------------ modes
    @property
    def mass(self) -> scipy.sparse.csr_matrix:
        """Modal mass matrix diag(m̄L/2) (kg; the dense reference path's, built when asked)."""
        return sparse_from_banded(self.mass_banded)

    @property
    def stiffness(self) -> scipy.sparse.csr_matrix:
        """Modal stiffness matrix diag((m̄L/2)ω_n²) (N/m)."""
        return sparse_from_banded(self.stiffness_banded)

    @property
    def damping(self) -> scipy.sparse.csr_matrix:
        """Modal damping matrix diag((m̄L/2)·2ζω_n) (N·s/m)."""
        return sparse_from_banded(self.damping_banded)

    def frequencies(self, modes: int = 5) -> np.ndarray:
        """The first ``modes`` (at most ``self.modes``) natural frequencies, Hz ascending."""
        return self.omega[:int(modes)] / (2 * np.pi)

    def damping_ratios(self, modes: int = 5) -> np.ndarray:
        """Damping ratio of each of the first ``modes`` modes: ``damping_ratio`` on all."""
        return np.full(min(int(modes), self.modes), float(self.damping_ratio))

    # ---------------------------------------------------------- interpolation
    def shapes(self, x: np.ndarray):
        """φ_n, φ_n', φ_n'' at positions x (m) on the deck: arrays (len(x), modes)."""
        x = np.asarray(x, dtype=float)
        psi, d1, d2 = self._basis(x)
        if self._coefficients is None:
            return psi, d1, d2
        v = self._coefficients
        return psi @ v, d1 @ v, d2 @ v

    def contact_shapes(self, x: np.ndarray):
        """``(dofs, N, N1, N2)`` at positions x, each (len(x), modes): every mode, with
        positions off the bridge pointing at the ground index ``modes`` with zero weight
        (:class:`~vbi_ros.physics.bridge.BridgeModel`)."""
        x = np.ascontiguousarray(x, dtype=float)
        if self._coefficients is None:       # undamaged: the sines, in one compiled pass
            from ._fast import sine_contact_shapes

            shape = (x.size, self.n_dof)
            dofs = np.empty(shape, dtype=np.int64)
            N, N1, N2 = np.empty(shape), np.empty(shape), np.empty(shape)
            sine_contact_shapes(x, float(self.length), dofs, N, N1, N2)
            return dofs, N, N1, N2
        on = (x >= 0.0) & (x <= self.length)
        N, N1, N2 = self.shapes(np.where(on, x, 0.0))
        off = ~on
        dofs = np.tile(np.arange(self.n_dof), (x.size, 1))
        for a, fill in ((dofs, self.n_dof), (N, 0.0), (N1, 0.0), (N2, 0.0)):   # in place: rows off the deck
            a[off] = fill
        return dofs, N, N1, N2

    def interpolation(self, x: float):
        """``(dofs, n, d1, d2)`` at one position x (m): all modes on the deck, empty off it."""
        if x < 0.0 or x > self.length:
            empty = np.zeros(0)
            return np.zeros(0, dtype=np.int64), empty, empty, empty
        N, N1, N2 = self.shapes(np.array([float(x)]))
        return np.arange(self.n_dof), N[0], N1[0], N2[0]

    def deflection_at(self, x: float, q: np.ndarray) -> float:
        """w(x) = Σ φ_n(x) Y_n (m)."""
        dofs, n, _, _ = self.interpolation(x)
        return float(n @ q[dofs])
