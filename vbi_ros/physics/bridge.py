"""What the coupled stepper needs from a bridge model, and the damage zones both models share.

Two models of the simply supported Euler-Bernoulli bridge implement :class:`BridgeModel`:
:class:`vbi_ros.physics.beam.Bridge` (Hermitian finite elements, the paper's, model
``"fe"``) and :class:`vbi_ros.physics.modal.ModalBridge` (analytic modes, model
``"modal"``).  The stepper (:mod:`vbi_ros.physics.vbi`) sees a bridge only through this
interface: banded mass, stiffness and damping matrices of its DOFs, and the shape functions
{N}, {N'}, {N''} of the deck deflection at any point with the DOFs they act on.  A finite
element bridge has half-bandwidth 3 and a contact "element" of 4 DOFs; a modal bridge is
diagonal (bandwidth 0) and every mode acts at every point (contact width = modes).

Damage (:class:`DamageZone`) is a loss of flexural rigidity EI over a stretch of the deck,
EI(x) = EI₀ (1 − stiffness_loss) for start ≤ x ≤ end; mass is unchanged.  Conventions:
docs/conventions.md ("Damage zones").
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable, Protocol, Sequence

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import scipy.sparse

__all__ = ["BridgeModel", "DamageZone", "MAX_STIFFNESS_LOSS", "check_damage_zones", "rigidity_segments",
           "damage_zones", "BRIDGE_MODELS"]

#: the two bridge models (``bridge.model``)
BRIDGE_MODELS = ("fe", "modal")
#: largest fraction of EI a zone may lose (a beam that loses all of it is a hinge, not a bridge)
MAX_STIFFNESS_LOSS = 0.9


@dataclass(frozen=True)
class DamageZone:
    """EI reduced to (1 − ``stiffness_loss``) EI₀ for ``start`` ≤ x ≤ ``end`` (m from the
    left support)."""

    start: float
    end: float
    stiffness_loss: float


def damage_zones(start: Iterable[float] = (), end: Iterable[float] = (),
                 stiffness_loss: Iterable[float] = ()) -> tuple[DamageZone, ...]:
    """Zones from three equal-length sequences (the ``bridge.damage.*`` parameters)."""
    start, end, stiffness_loss = tuple(start), tuple(end), tuple(stiffness_loss)
    if not len(start) == len(end) == len(stiffness_loss):
        raise ValueError(f"damage start, end and stiffness_loss need equal lengths, got "
                         f"{len(start)}, {len(end)}, {len(stiffness_loss)}")
    return tuple(DamageZone(float(a), float(b), float(c)) for a, b, c in zip(start, end, stiffness_loss))


def check_damage_zones(zones: Sequence[DamageZone], length: float) -> None:
    """Raise ValueError unless every zone lies in [0, L], has start < end, loses a fraction
    of EI in [0, MAX_STIFFNESS_LOSS], and no two zones overlap (they may touch)."""
    for i, z in enumerate(zones):
        if not (0.0 <= z.start < z.end <= length):
            raise ValueError(f"damage zone {i} [{z.start:g}, {z.end:g}] m is not a stretch of the span "
                             f"[0, {length:g}] m with start < end")
        if not 0.0 <= z.stiffness_loss <= MAX_STIFFNESS_LOSS:
            raise ValueError(f"damage zone {i} stiffness_loss {z.stiffness_loss:g} outside "
                             f"[0, {MAX_STIFFNESS_LOSS:g}]")
    order = sorted(range(len(zones)), key=lambda i: zones[i].start)
    for i, j in zip(order, order[1:]):
        if zones[j].start < zones[i].end:
            raise ValueError(f"damage zones {i} [{zones[i].start:g}, {zones[i].end:g}] m and {j} "
                             f"[{zones[j].start:g}, {zones[j].end:g}] m overlap")


def rigidity_segments(length: float, zones: Sequence[DamageZone]) -> list[tuple[float, float, float]]:
    """The deck cut into stretches of constant EI: ``[(x0, x1, EI/EI₀)]`` covering [0, L] in
    order (undamaged stretches have factor 1; zones that lose nothing are not cut out)."""
    cuts = {0.0, float(length)}
    for z in zones:
        if z.stiffness_loss > 0.0:
            cuts.update((z.start, z.end))
    cuts = sorted(cuts)
    out = []
    for x0, x1 in zip(cuts[:-1], cuts[1:]):
        mid = 0.5 * (x0 + x1)
        factor = 1.0
        for z in zones:
            if z.start <= mid <= z.end:
                factor = 1.0 - z.stiffness_loss
        out.append((x0, x1, factor))
    return out


class BridgeModel(Protocol):
    """The interface of a bridge model to the coupled stepper (SI units).

    Matrices are of the bridge's ``n_dof`` generalized coordinates {q_b} (FE nodal
    deflections and rotations, or modal amplitudes), in LAPACK upper banded storage
    ``ab[u + i - j, j] = A[i, j]`` with ``u = bandwidth``, shape ``(bandwidth + 1, n_dof)``.
    The damping matrix is [c_b] = a_M [m_b] + β_K [k_b] + D with a_M =
    ``damping_mass_factor``, β_K = ``damping_stiffness_factor`` (Rayleigh damping) and D =
    ``damping_banded`` (explicit, e.g. per-mode damping of a modal bridge).  The
    proportional parts are kept apart so that the stepper folds a_M into its mass product
    and never forms [k_b]{v} (on fine meshes that product cancels to a few digits and
    raised the noise floor of the contact response tenfold; docs/bridge-models.md).

    ``contact_shapes(x)`` gives, for an array of deck positions x (m), arrays of shape
    ``(len(x), contact_width)``: the DOF indices and {N(x)}, {N'(x)}, {N''(x)} on them, so
    that w(x) = Σ N[k, i] q_b[dofs[k, i]].  Positions off the deck (x < 0 or x > L) and
    constrained DOFs point at the "ground" index ``n_dof`` with zero weight.
    ``interpolation(x)`` is the same for one position, restricted to the DOFs that act there.
    Optional ``sine_modes``: True when the DOFs are amplitudes of sin(iπx/L), i = 1 …
    ``n_dof`` (then ``contact_width`` = ``n_dof``, and the compiled step evaluates them at
    the contact point instead of reading tables); absent means False.  Optional
    ``hermite_elements``: True for the finite element beam of cubic Hermitian elements
    (:class:`vbi_ros.physics.beam.Bridge`, with its ``nodes``, ``free_index``,
    ``uniform`` and ``element_length``), whose shapes the compiled step evaluates too.
    """

    model: str
    length: float
    n_dof: int
    bandwidth: int
    contact_width: int
    mass_banded: np.ndarray
    stiffness_banded: np.ndarray
    damping_banded: np.ndarray
    damping_mass_factor: float
    damping_stiffness_factor: float

    @property
    def mass(self) -> scipy.sparse.spmatrix: ...

    @property
    def stiffness(self) -> scipy.sparse.spmatrix: ...

    @property
    def damping(self) -> scipy.sparse.spmatrix: ...

    def frequencies(self, modes: int = 5) -> np.ndarray: ...

    def damping_ratios(self, modes: int = 5) -> np.ndarray: ...

    def contact_shapes(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...

    def interpolation(self, x: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...
