"""The 3D two-node Timoshenko beam element (thesis §2.3), one class, matrices as named methods.

Degrees of freedom per node, in this order (thesis Eq. 2.11)::

    u1 (axial), u2, u3 (lateral), theta1 (torsion), theta2, theta3 (bending rotations)

so an element has 12 DOFs, node 1 first.  The x1-x2 bending plane carries (u2, theta3) with
theta3 = +du2/dx1 without shear deformation; the x1-x3 plane carries (u3, theta2) with
theta2 = -du3/dx1 (right-hand rule), exactly the sign pattern of the thesis's Eq. 2.14-2.15.

Bending uses the interdependent (Friedman-Kosmatka) Timoshenko interpolation: cubic lateral
displacement and quadratic rotation, coupled through the shear parameter
Phi = 12 E I / (k_s G A l^2).  With it, the bending + shear stiffness is exact for a
statically loaded Timoshenko beam, and every matrix is the thesis's integral (Eq. 2.22-2.24,
2.36-2.40) of these shape functions, evaluated by Gauss-Legendre quadrature that is exact for
the polynomial degrees involved.

Shear coefficient: Cowper (1966) for a hollow circle with diameter ratio m = ID/OD,

    k_s = 6 (1 + nu) (1 + m^2)^2 / ((7 + 6 nu) (1 + m^2)^2 + (20 + 12 nu) m^2),

(0.7140 for nu = 0.3, m = 1/3: the thesis's collar; 0.886 would be a solid circle).

Beam theories, by the two switches of the element:

=================  =====================  ==================  ==========================
beam               ``shear_coefficient``  ``rotary_inertia``  configuration
=================  =====================  ==================  ==========================
Timoshenko         k_s > 0                True                ``shear_coefficient="cowper"``
Rayleigh           0 (Phi = 0)            True                ``shear_coefficient="none"``
Euler-Bernoulli    0 (Phi = 0)            False               ... and ``rotary_inertia=false``
=================  =====================  ==================  ==========================

With Phi = 0 the shape functions are the cubic Hermite polynomials; dropping the rotary mass
M_R as well leaves the classical Euler-Bernoulli element.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import annulus_area

#: Gauss-Legendre points: 4 integrate polynomials up to degree 7 exactly; the highest here is
#: degree 6 (cubic x cubic in the translational mass) and 5 (linear tension x quadratic^2).
QUADRATURE_POINTS = 4
_XI, _WEIGHTS = np.polynomial.legendre.leggauss(QUADRATURE_POINTS)
_XI = 0.5 * (_XI + 1.0)          # map [-1, 1] -> [0, 1]
_WEIGHTS = 0.5 * _WEIGHTS

# Local DOF indices (0..11) of each motion, and the rotation sign of the x1-x3 plane.
AXIAL_DOFS = (0, 6)
TORSION_DOFS = (3, 9)
PLANE_X2_DOFS = (1, 5, 7, 11)      # (u2, theta3) at node 1, then node 2
PLANE_X3_DOFS = (2, 4, 8, 10)      # (u3, theta2) at node 1, then node 2
PLANE_X3_SIGNS = np.array([1.0, -1.0, 1.0, -1.0])


def cowper_shear_coefficient(outer_diameter: float, inner_diameter: float, poisson_ratio: float) -> float:
    """Cowper's shear coefficient of a hollow circular section (dimensionless)."""
    m2 = (inner_diameter / outer_diameter) ** 2
    nu = poisson_ratio
    return 6.0 * (1.0 + nu) * (1.0 + m2) ** 2 / ((7.0 + 6.0 * nu) * (1.0 + m2) ** 2 + (20.0 + 12.0 * nu) * m2)


@dataclass(frozen=True)
class TimoshenkoBeamElement:
    """Uniform hollow circular beam element of length ``length`` [m].

    ``tension_start`` and ``tension_end`` are the axial tension F_G [N] at node 1 and node 2;
    the stress-stiffening matrix integrates a tension varying linearly between them.
    ``shear_coefficient`` of 0 means no shear deformation (a Rayleigh beam while
    ``rotary_inertia`` is on, Euler-Bernoulli with it off).
    """

    length: float                 # m
    outer_diameter: float         # m
    inner_diameter: float         # m
    youngs_modulus: float         # Pa
    shear_modulus: float          # Pa
    density: float                # kg/m^3
    shear_coefficient: float      # -, k_s (0: no shear deformation)
    tension_start: float = 0.0    # N
    tension_end: float = 0.0      # N
    rotary_inertia: bool = True   # include M_R (False with k_s = 0: Euler-Bernoulli)

    # --- section properties ---------------------------------------------------------------
    @property
    def area(self) -> float:
        """A [m^2]."""
        return annulus_area(self.outer_diameter, self.inner_diameter)

    @property
    def second_moment(self) -> float:
        """I about a diameter [m^4]."""
        return math.pi / 64.0 * (self.outer_diameter ** 4 - self.inner_diameter ** 4)

    @property
    def polar_moment(self) -> float:
        """J = 2 I [m^4]."""
        return 2.0 * self.second_moment

    @property
    def shear_parameter(self) -> float:
        """Phi = 12 E I / (k_s G A l^2) [-]."""
        if self.shear_coefficient == 0.0:
            return 0.0
        return 12.0 * self.youngs_modulus * self.second_moment / (
            self.shear_coefficient * self.shear_modulus * self.area * self.length ** 2)

    @property
    def mass(self) -> float:
        """rho A l [kg]."""
        return self.density * self.area * self.length

    # --- 12 x 12 matrices -------------------------------------------------------------------
    def mass_matrix(self) -> np.ndarray:
        """Consistent mass [kg, kg m, kg m^2]: translational + rotary + torsional (Eq. 2.21)."""
        return self.translational_mass() + self.rotary_mass() + self.torsional_mass()

    def stiffness_matrix(self) -> np.ndarray:
        """K_A + K_T + K_S + K_B + K_G (Eq. 2.35)."""
        return (self.axial_stiffness() + self.torsional_stiffness() + self.bending_stiffness()
                + self.shear_stiffness() + self.geometric_stiffness())

    def translational_mass(self) -> np.ndarray:
        """M_T = int N_T^T rho A N_T dx (Eq. 2.22): axial and both lateral translations."""
        rho_a, l = self.density * self.area, self.length
        axial = rho_a * l / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]])
        lateral = rho_a * self._integrate(lambda n_v, dn_v, n_t, dn_t, f: np.outer(n_v, n_v))
        return _assemble(axial=axial, bending=lateral)

    def rotary_mass(self) -> np.ndarray:
        """M_R = int N_R^T rho I N_R dx (Eq. 2.23): rotary inertia of the bending rotations
        [kg m^2]; zero without ``rotary_inertia``."""
        if not self.rotary_inertia:
            return np.zeros((12, 12))
        rho_i = self.density * self.second_moment
        rotary = rho_i * self._integrate(lambda n_v, dn_v, n_t, dn_t, f: np.outer(n_t, n_t))
        return _assemble(bending=rotary)

    def torsional_mass(self) -> np.ndarray:
        """M_phi = int N_phi^T rho J N_phi dx (Eq. 2.24)."""
        rho_j, l = self.density * self.polar_moment, self.length
        return _assemble(torsion=rho_j * l / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]]))

    def axial_stiffness(self) -> np.ndarray:
        """K_A (Eq. 2.36) [N/m]."""
        k = self.youngs_modulus * self.area / self.length
        return _assemble(axial=k * np.array([[1.0, -1.0], [-1.0, 1.0]]))

    def torsional_stiffness(self) -> np.ndarray:
        """K_T (Eq. 2.37) [N m/rad]."""
        k = self.shear_modulus * self.polar_moment / self.length
        return _assemble(torsion=k * np.array([[1.0, -1.0], [-1.0, 1.0]]))

    def bending_stiffness(self) -> np.ndarray:
        """K_B = int E I N_R'^T N_R' dx (Eq. 2.39)."""
        ei = self.youngs_modulus * self.second_moment
        return _assemble(bending=ei * self._integrate(lambda n_v, dn_v, n_t, dn_t, f: np.outer(dn_t, dn_t)))

    def shear_stiffness(self) -> np.ndarray:
        """K_S = int k_s G A (N_T' - N_R)^T (N_T' - N_R) dx (Eq. 2.38); zero without shear."""
        if self.shear_coefficient == 0.0:
            return np.zeros((12, 12))
        kga = self.shear_coefficient * self.shear_modulus * self.area
        gamma = lambda n_v, dn_v, n_t, dn_t, f: np.outer(dn_v - n_t, dn_v - n_t)  # noqa: E731
        return _assemble(bending=kga * self._integrate(gamma))

    def geometric_stiffness(self) -> np.ndarray:
        """K_G = int F_G(x) N_T'^T N_T' dx (Eq. 2.40), tension linear between the nodes [N/m]."""
        return _assemble(bending=self._integrate(lambda n_v, dn_v, n_t, dn_t, f: f * np.outer(dn_v, dn_v)))

    # --- shape functions ------------------------------------------------------------------
    def shape_functions(self, xi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Plane shape functions at xi = x/l in [0, 1] for DOFs (v1, phi1, v2, phi2).

        Returns (N_v, dN_v/dx, N_phi, dN_phi/dx): lateral displacement, its slope, the section
        rotation and its derivative.  phi is +dv/dx without shear (Phi = 0).
        """
        l, p = self.length, self.shear_parameter
        c = 1.0 / (1.0 + p)
        n_v = c * np.array([
            2 * xi ** 3 - 3 * xi ** 2 - p * xi + 1 + p,
            l * (xi ** 3 - (2 + p / 2) * xi ** 2 + (1 + p / 2) * xi),
            -2 * xi ** 3 + 3 * xi ** 2 + p * xi,
            l * (xi ** 3 - (1 - p / 2) * xi ** 2 - (p / 2) * xi)])
        dn_v = c / l * np.array([
            6 * xi ** 2 - 6 * xi - p,
            l * (3 * xi ** 2 - (4 + p) * xi + 1 + p / 2),
            -6 * xi ** 2 + 6 * xi + p,
            l * (3 * xi ** 2 - (2 - p) * xi - p / 2)])
        n_t = c * np.array([
            6.0 / l * (xi ** 2 - xi),
            3 * xi ** 2 - (4 + p) * xi + 1 + p,
            -6.0 / l * (xi ** 2 - xi),
            3 * xi ** 2 - (2 - p) * xi])
        dn_t = c / l * np.array([
            6.0 / l * (2 * xi - 1),
            6 * xi - (4 + p),
            -6.0 / l * (2 * xi - 1),
            6 * xi - (2 - p)])
        return n_v, dn_v, n_t, dn_t

    def _integrate(self, integrand) -> np.ndarray:
        """int_0^l integrand(N_v, N_v', N_phi, N_phi', F_G(x)) dx by Gauss-Legendre."""
        total = np.zeros((4, 4))
        for xi, w in zip(_XI, _WEIGHTS):
            tension = (1.0 - xi) * self.tension_start + xi * self.tension_end
            total += w * integrand(*self.shape_functions(xi), tension)
        return total * self.length


def _assemble(axial=None, torsion=None, bending=None) -> np.ndarray:
    """Scatter 2x2 axial/torsion and 4x4 plane blocks into the 12x12 element matrix.

    The same plane block serves both bending planes; the x1-x3 plane sees it through the sign
    flip theta2 = -du3/dx1.
    """
    out = np.zeros((12, 12))
    if axial is not None:
        out[np.ix_(AXIAL_DOFS, AXIAL_DOFS)] += axial
    if torsion is not None:
        out[np.ix_(TORSION_DOFS, TORSION_DOFS)] += torsion
    if bending is not None:
        out[np.ix_(PLANE_X2_DOFS, PLANE_X2_DOFS)] += bending
        flipped = bending * np.outer(PLANE_X3_SIGNS, PLANE_X3_SIGNS)
        out[np.ix_(PLANE_X3_DOFS, PLANE_X3_DOFS)] += flipped
    return out
