"""A lumped torsional chain: rotary table (or top drive), string inertias, bit.

Inertias ``J_1`` (table) ... ``J_n`` (bit) are joined by springs ``k_i`` and dashpots ``c_i``
(``i = 1..n-1``); the table has a viscous damping ``c_t`` to ground and the drive torque ``u``;
the bit has a viscous damping ``c_b`` and the bit friction torque ``T_b``.  The state is

    x = (w_1, ..., w_n, z_1, ..., z_{n-1}),   z_i = phi_i - phi_{i+1}  (twist of spring i) [rad/s, rad]

so the rigid rotation angle, which no force depends on, is not a state (as in
Navarro-Lopez & Cortes 2007 and code/drillstring.m of alwaysuu/active-control-for-drill-string-systems).
The bit equation is ``J_n w_n' = T_net - T_b`` with the net torque of the string and the bit
damping on the bit, ``T_net = c_{n-1} (w_{n-1} - w_n) + k_{n-1} z_{n-1} - c_b w_n``.

Modes: :data:`STUCK` (``w_n = 0`` held while ``|T_net| <= T_s``), :data:`SLIP_FORWARD`,
:data:`SLIP_BACKWARD` (friction of the slip direction), and :data:`SMOOTH` (the regularised law).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .bit_friction import BitFriction

__all__ = ["STUCK", "SLIP_FORWARD", "SLIP_BACKWARD", "SMOOTH", "TorsionalChain", "nlc_2007_chain"]

STUCK = 0
SLIP_FORWARD = 1
SLIP_BACKWARD = -1
#: Regularised friction law: one smooth vector field, no switching.
SMOOTH = 2


def _positive_tuple(name: str, values, allow_zero: bool) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    for i, v in enumerate(out):
        if not math.isfinite(v) or v < 0.0 or (v == 0.0 and not allow_zero):
            rule = ">= 0" if allow_zero else "> 0"
            raise ValueError(f"{name}[{i}]: must be finite and {rule}, got {v!r}")
    return out


@dataclass(frozen=True)
class TorsionalChain:
    """Parameters of the chain (validated on construction; SI units in the names).

    Attributes
    ----------
    inertias_kg_m2 : tuple of float
        ``J_1`` (table) ... ``J_n`` (bit), n >= 2, each > 0.
    stiffnesses_nm_per_rad : tuple of float
        ``k_1 .. k_{n-1}`` [N m/rad], each > 0.
    dampings_nms_per_rad : tuple of float
        ``c_1 .. c_{n-1}`` [N m s/rad], each >= 0.
    table_damping_nms_per_rad : float
        ``c_t`` [N m s/rad], >= 0.
    bit_damping_nms_per_rad : float
        ``c_b`` [N m s/rad], >= 0.
    drive_torque_nm : float
        Constant drive torque ``u`` on the table [N m] (open loop).
    bit : BitFriction
        The bit friction law (weight on bit, radius, coefficients, stick band).
    reg_speed_rad_s : float
        Regularisation speed of the :data:`SMOOTH` law [rad/s], > 0.
    """

    inertias_kg_m2: tuple
    stiffnesses_nm_per_rad: tuple
    dampings_nms_per_rad: tuple
    table_damping_nms_per_rad: float
    bit_damping_nms_per_rad: float
    drive_torque_nm: float
    bit: BitFriction = field(default_factory=BitFriction)
    reg_speed_rad_s: float = 1e-3

    def __post_init__(self) -> None:
        inertias = _positive_tuple("inertias_kg_m2", self.inertias_kg_m2, allow_zero=False)
        if len(inertias) < 2:
            raise ValueError(f"inertias_kg_m2: need at least 2 (table and bit), got {len(inertias)}")
        object.__setattr__(self, "inertias_kg_m2", inertias)
        for name, allow_zero in (("stiffnesses_nm_per_rad", False), ("dampings_nms_per_rad", True)):
            values = _positive_tuple(name, getattr(self, name), allow_zero)
            if len(values) != len(inertias) - 1:
                raise ValueError(f"{name}: need {len(inertias) - 1} values (one per spring), got {len(values)}")
            object.__setattr__(self, name, values)
        for name in ("table_damping_nms_per_rad", "bit_damping_nms_per_rad", "reg_speed_rad_s"):
            _positive_tuple(name, (getattr(self, name),), allow_zero=(name != "reg_speed_rad_s"))
        if not math.isfinite(self.drive_torque_nm):
            raise ValueError(f"drive_torque_nm: must be finite, got {self.drive_torque_nm!r}")
        if not isinstance(self.bit, BitFriction):
            raise ValueError(f"bit: expected a BitFriction, got {type(self.bit).__name__}")

    @property
    def n_inertias(self) -> int:
        return len(self.inertias_kg_m2)

    @property
    def dim(self) -> int:
        """State dimension ``2 n - 1``."""
        return 2 * self.n_inertias - 1

    @property
    def bit_index(self) -> int:
        """Index of the bit speed ``w_n`` in the state."""
        return self.n_inertias - 1

    @cached_property
    def linear_matrix(self) -> np.ndarray:
        """``A`` [1/s, rad/s per rad]: ``x' = A x + b u`` without the bit friction."""
        n, J = self.n_inertias, np.array(self.inertias_kg_m2)
        A = np.zeros((self.dim, self.dim))
        for i, (k, c) in enumerate(zip(self.stiffnesses_nm_per_rad, self.dampings_nms_per_rad)):
            # spring/dashpot i between inertias i and i+1: torque k z_i + c (w_i - w_{i+1})
            for row, sign in ((i, -1.0), (i + 1, 1.0)):
                A[row, i] += sign * c / J[row]
                A[row, i + 1] -= sign * c / J[row]
                A[row, n + i] += sign * k / J[row]
            A[n + i, i], A[n + i, i + 1] = 1.0, -1.0
        A[0, 0] -= self.table_damping_nms_per_rad / J[0]
        A[n - 1, n - 1] -= self.bit_damping_nms_per_rad / J[n - 1]
        return A

    @cached_property
    def drive_vector(self) -> np.ndarray:
        """``b u`` [rad/s^2]: the drive torque's acceleration of the table."""
        b = np.zeros(self.dim)
        b[0] = self.drive_torque_nm / self.inertias_kg_m2[0]
        return b

    @cached_property
    def net_torque_gradient(self) -> np.ndarray:
        """d T_net / dx [N m per state unit] (``T_net`` is linear in x)."""
        return self.linear_matrix[self.bit_index] * self.inertias_kg_m2[-1]

    def net_bit_torque(self, x: np.ndarray) -> float:
        """``T_net`` [N m]: string and bit damping torque on the bit."""
        return float(self.net_torque_gradient @ x)

    def friction_torque(self, x: np.ndarray, mode: int) -> float:
        """Bit friction torque [N m] in ``mode`` (on a stuck bit: the reaction ``T_net``)."""
        w = x[self.bit_index]
        if mode == STUCK:
            return self.net_bit_torque(x)
        if mode == SMOOTH:
            return self.bit.regularised_torque(w, self.reg_speed_rad_s)
        return self.bit.slip_torque(w, direction=float(mode))

    def rhs(self, x: np.ndarray, mode: int) -> np.ndarray:
        """``x'`` in ``mode``."""
        dx = self.linear_matrix @ x + self.drive_vector
        b = self.bit_index
        if mode == STUCK:
            dx[b] = 0.0
        else:
            dx[b] -= self.friction_torque(x, mode) / self.inertias_kg_m2[-1]
        return dx

    def jacobian(self, x: np.ndarray, mode: int) -> np.ndarray:
        """``d x' / d x`` in ``mode``."""
        Jm = self.linear_matrix.copy()
        b = self.bit_index
        if mode == STUCK:
            Jm[b] = 0.0
        elif mode == SMOOTH:
            Jm[b, b] -= self.bit.regularised_slope(x[b], self.reg_speed_rad_s) / self.inertias_kg_m2[-1]
        else:
            Jm[b, b] -= self.bit.slip_torque_slope(x[b]) / self.inertias_kg_m2[-1]
        return Jm

    def bit_slope_curvature(self, w_rad_s: float) -> float:
        """d/dw of the regularised bit row's Jacobian entry [1/rad], by a
        central difference of the analytic slope (only Newton iterations use it)."""
        h = 1e-6 * self.reg_speed_rad_s
        slope = self.bit.regularised_slope
        return -(slope(w_rad_s + h, self.reg_speed_rad_s) - slope(w_rad_s - h, self.reg_speed_rad_s)) / (
            2.0 * h * self.inertias_kg_m2[-1])

    def mode_of(self, x: np.ndarray) -> int:
        """Mode of a state under the Karnopp rule: a bit slower than the stick band whose net
        torque is within the static limit is stuck; otherwise it slips in the direction of its
        speed, or, from rest, of the net torque."""
        w = x[self.bit_index]
        if abs(w) >= self.bit.stick_band_rad_s:
            return SLIP_FORWARD if w > 0.0 else SLIP_BACKWARD
        t_net = self.net_bit_torque(x)
        if abs(t_net) <= self.bit.static_limit_nm:
            return STUCK
        return SLIP_FORWARD if t_net > 0.0 else SLIP_BACKWARD


def nlc_2007_chain(drive_torque_nm: float = 10_000.0, wob_n: float = 97_347.0, **bit_overrides) -> TorsionalChain:
    """The 4-DOF chain of Navarro-Lopez & Cortes (2007), values as in code/drillstring.m of
    alwaysuu/active-control-for-drill-string-systems: J = 930, 2782.25, 750, 471.9698 kg m^2;
    k = 698.063, 1080, 907.48 N m/rad; c = 139.6126, 190, 181.49 N m s/rad; c_t = 425,
    c_b = 50 N m s/rad; R_b = 0.155575 m, mu_cb 0.5, mu_sb 0.8, gamma_b 0.9, v_f 1 rad/s,
    D_v = 1e-6 rad/s.  Open loop with ``u = drive_torque_nm`` and ``wob = wob_n``."""
    return TorsionalChain(
        inertias_kg_m2=(930.0, 2782.25, 750.0, 471.9698),
        stiffnesses_nm_per_rad=(698.063, 1080.0, 907.48),
        dampings_nms_per_rad=(139.6126, 190.0, 181.49),
        table_damping_nms_per_rad=425.0,
        bit_damping_nms_per_rad=50.0,
        drive_torque_nm=drive_torque_nm,
        bit=BitFriction(wob_n=wob_n, **bit_overrides))
