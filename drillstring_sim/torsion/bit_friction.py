"""Bit-rock friction torque of Navarro-Lopez & Cortes (2007), SI units throughout.

    mu_b(w)  = mu_cb + (mu_sb - mu_cb) exp(-gamma_b |w| / v_f)
    T_b(w)   = wob R_b mu_b(w) sign(w)                       (slipping, |w| >= D_v)

**Sticking** (Karnopp): inside the band |w| < D_v the bit is at rest and the friction torque
balances the net torque ``T_net`` the string applies to it, up to the static limit
``T_s = wob R_b mu_sb``; beyond it the bit breaks free with ``T_s sign(T_net)``.  Because
``mu_b(0) = mu_sb`` the torque is continuous at break-away.

**Regularised law** (cross-check): ``sign(w)`` replaced by ``tanh(w / w_reg)`` with the
regularisation speed ``w_reg`` [rad/s]; no stick state, the bit creeps at
``|w| ~ w_reg |T_net| / T_s`` while "stuck".

Source: E. M. Navarro-Lopez and D. Cortes, "Sliding-mode control of a multi-DOF oilwell
drillstring with stick-slip oscillations", ACC 2007, Eq. (5)-(7); the Karnopp form as in the
public re-implementation alwaysuu/active-control-for-drill-string-systems (code/drillstring.m).
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

__all__ = ["BitFriction"]


@dataclass(frozen=True)
class BitFriction:
    """Parameters of the bit friction law (validated on construction).

    Attributes
    ----------
    wob_n : float
        Weight on bit [N], >= 0.
    bit_radius_m : float
        Bit radius R_b [m], > 0.
    mu_cb : float
        Coulomb (high-speed) friction coefficient [-], > 0.
    mu_sb : float
        Static friction coefficient [-], >= mu_cb.
    gamma_b : float
        Velocity-weakening rate gamma_b [-], >= 0.
    v_f_rad_s : float
        Reference speed v_f of the weakening [rad/s], > 0.
    stick_band_rad_s : float
        Karnopp band D_v [rad/s], > 0: a bit slower than this is at rest.
    """

    wob_n: float = 97_347.0
    bit_radius_m: float = 0.155575
    mu_cb: float = 0.5
    mu_sb: float = 0.8
    gamma_b: float = 0.9
    v_f_rad_s: float = 1.0
    stick_band_rad_s: float = 1e-6

    def __post_init__(self) -> None:
        for name in ("wob_n", "bit_radius_m", "mu_cb", "mu_sb", "gamma_b", "v_f_rad_s", "stick_band_rad_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
                raise ValueError(f"{name}: expected a finite number, got {value!r}")
        checks = (("wob_n", self.wob_n >= 0.0, "must be >= 0 N"),
                  ("bit_radius_m", self.bit_radius_m > 0.0, "must be > 0 m"),
                  ("mu_cb", self.mu_cb > 0.0, "must be > 0"),
                  ("mu_sb", self.mu_sb >= self.mu_cb, f"must be >= mu_cb ({self.mu_cb})"),
                  ("gamma_b", self.gamma_b >= 0.0, "must be >= 0"),
                  ("v_f_rad_s", self.v_f_rad_s > 0.0, "must be > 0 rad/s"),
                  ("stick_band_rad_s", self.stick_band_rad_s > 0.0, "must be > 0 rad/s"))
        for name, ok, rule in checks:
            if not ok:
                raise ValueError(f"{name}: {rule}, got {getattr(self, name)!r}")

    @property
    def torque_scale_nm(self) -> float:
        """wob R_b [N m]."""
        return self.wob_n * self.bit_radius_m

    @property
    def static_limit_nm(self) -> float:
        """Static limit T_s = wob R_b mu_sb [N m] of the net torque on a stuck bit."""
        return self.torque_scale_nm * self.mu_sb

    def mu(self, w_rad_s: float) -> float:
        """Friction coefficient mu_b(w) [-] at bit speed ``w`` [rad/s]."""
        return self.mu_cb + (self.mu_sb - self.mu_cb) * math.exp(-self.gamma_b * abs(w_rad_s) / self.v_f_rad_s)

    def slip_torque(self, w_rad_s: float, direction: float | None = None) -> float:
        """Slipping friction torque T_b [N m] at speed ``w`` [rad/s].

        ``direction`` (+1 / -1) is the slip direction; it defaults to sign(w) and must be given
        at ``w = 0`` (a bit starting to slip), where the torque is ``direction * T_s``.
        """
        s = math.copysign(1.0, w_rad_s) if direction is None else direction
        return self.torque_scale_nm * self.mu(w_rad_s) * s

    def slip_torque_slope(self, w_rad_s: float) -> float:
        """dT_b/dw [N m s/rad] while slipping: the (negative) velocity-weakening damping."""
        return (-self.torque_scale_nm * (self.mu_sb - self.mu_cb) * self.gamma_b / self.v_f_rad_s
                * math.exp(-self.gamma_b * abs(w_rad_s) / self.v_f_rad_s))

    def karnopp_torque(self, w_rad_s: float, net_torque_nm: float) -> float:
        """Friction torque [N m] of the Karnopp law at speed ``w`` [rad/s] under the net
        torque ``net_torque_nm`` [N m] the string and bit damping apply to the bit."""
        if abs(w_rad_s) >= self.stick_band_rad_s:
            return self.slip_torque(w_rad_s)
        if abs(net_torque_nm) <= self.static_limit_nm:
            return net_torque_nm
        return math.copysign(self.static_limit_nm, net_torque_nm)

    def regularised_torque(self, w_rad_s: float, reg_speed_rad_s: float) -> float:
        """Smooth friction torque [N m]: ``wob R_b mu_b(w) tanh(w / reg_speed)``."""
        return self.torque_scale_nm * self.mu(w_rad_s) * math.tanh(w_rad_s / reg_speed_rad_s)

    def regularised_slope(self, w_rad_s: float, reg_speed_rad_s: float) -> float:
        """d/dw of :meth:`regularised_torque` [N m s/rad]."""
        th = math.tanh(w_rad_s / reg_speed_rad_s)
        dmu = -(self.mu_sb - self.mu_cb) * self.gamma_b / self.v_f_rad_s * math.exp(
            -self.gamma_b * abs(w_rad_s) / self.v_f_rad_s) * np.sign(w_rad_s)
        return self.torque_scale_nm * (dmu * th + self.mu(w_rad_s) * (1.0 - th * th) / reg_speed_rad_s)
