"""Test vehicle models: the paper's wheel-size two-mass model and the two classic ones.

=================  =====================================================================
model              what it is
=================  =====================================================================
``sprung_mass``    single sprung mass m_v on a spring-dashpot, point contact (m_u = 0,
                   R = 0): the classic SDOF moving oscillator.
``two_mass``       sprung mass m_v over an unsprung (axle) mass m_u, point contact (R = 0).
``wheel_two_mass`` the paper's model (Fig. 22.1): m_v over m_u riding on a rigid wheel of
                   radius R whose centre follows the envelope of the road (Eq. 22.5).
=================  =====================================================================

For ``sprung_mass`` the ``unsprung_mass`` and ``wheel_radius`` parameters are ignored,
for ``two_mass`` the ``wheel_radius`` is ignored (see :attr:`Vehicle.axle_mass`,
:attr:`Vehicle.radius`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Vehicle", "VEHICLE_MODELS"]

VEHICLE_MODELS = ("sprung_mass", "two_mass", "wheel_two_mass")


@dataclass(frozen=True)
class Vehicle:
    """Parameters of the test vehicle (SI units).

    ``sprung_mass`` m_v (kg), ``unsprung_mass`` m_u (kg), ``suspension_stiffness``
    k_v (N/m), ``damping_ratio`` ζ = c_v / (2 √(k_v m_v)) (-), ``wheel_radius`` R (m),
    ``speed`` v (m/s, constant, in +x), ``start_position`` x_c at t = 0 (m).
    ``contact_moment`` switches the paper's contact moment M_c = f_c Δx (Eq. 22.4) and
    the Δx terms of Eqs. (22.7)-(22.10) on or off.
    """

    model: str
    sprung_mass: float
    unsprung_mass: float
    suspension_stiffness: float
    damping_ratio: float
    wheel_radius: float
    speed: float
    start_position: float = 0.0
    contact_moment: bool = True

    def __post_init__(self) -> None:
        if self.model not in VEHICLE_MODELS:
            raise ValueError(f"vehicle model {self.model!r} not in {VEHICLE_MODELS}")

    @property
    def axle_mass(self) -> float:
        """Unsprung mass m_u used by the model (kg): 0 for ``sprung_mass``."""
        return 0.0 if self.model == "sprung_mass" else float(self.unsprung_mass)

    @property
    def radius(self) -> float:
        """Wheel radius R used by the model (m): 0 (point contact) unless ``wheel_two_mass``."""
        return float(self.wheel_radius) if self.model == "wheel_two_mass" else 0.0

    @property
    def suspension_damping(self) -> float:
        """c_v = 2 ζ √(k_v m_v) in N·s/m."""
        return 2.0 * self.damping_ratio * math.sqrt(self.suspension_stiffness * self.sprung_mass)

    @property
    def body_frequency(self) -> float:
        """√(k_v / m_v) / 2π in Hz: the body on a rigid axle."""
        return math.sqrt(self.suspension_stiffness / self.sprung_mass) / (2 * math.pi)

    @property
    def total_mass(self) -> float:
        return self.sprung_mass + self.axle_mass
