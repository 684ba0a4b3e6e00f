"""Assembly of the drill-string finite-element model and its boundary conditions.

Nodes run downward from the top of the modelled string (x = 0 m).  Without a drillpipe the
collar spans 0 <= x <= L; with one, the drillpipe spans 0 <= x <= L_p and the collar
L_p <= x <= L_p + L.  The stabilizers sit at the two ends of the collar, the imbalance and the
mud drag at its midspan.

Boundary conditions (thesis §4.1, §3.1):

* collar only: axial and torsional motion fixed at the top node, lateral motion free-free.
  The thesis found that leaving axial/torsional rigid modes free couples them into the
  "rigid" lateral modes and gives false positive Lyapunov exponents.
* with a drillpipe: all six DOFs fixed at the drillpipe's top (a cantilever 100 m up).

Gravity tension F_G(x) is the weight of everything hanging below x (the string hangs from the
top, the bit end is free).  ``gravity_tension`` chooses how it enters the stress-stiffening
matrix: ``"exact"`` integrates the true, linearly varying tension over each element;
``"element_top"`` holds it constant over each element at the element's top-node value, which
is what reproduces the thesis's Table 4.1 (its pendulum frequency falls with refinement
exactly as tabulated).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .config import ModelConfig, annulus_area
from .elements import TimoshenkoBeamElement, cowper_shear_coefficient

DOFS_PER_NODE = 6
U1, U2, U3, THETA1, THETA2, THETA3 = range(DOFS_PER_NODE)


@dataclass(frozen=True)
class Section:
    """A uniform run of elements: drillpipe or collar."""

    name: str
    length: float          # m
    outer_diameter: float  # m
    inner_diameter: float  # m
    elements: int

    @property
    def area(self) -> float:
        """Cross-section area [m^2]."""
        return annulus_area(self.outer_diameter, self.inner_diameter)


def sections_of(cfg: ModelConfig) -> list[Section]:
    """Top-to-bottom sections of the string described by ``cfg``."""
    out = []
    if cfg.has_drillpipe:
        out.append(Section("drillpipe", cfg.drillpipe_length, cfg.drillpipe_outer_diameter,
                           cfg.drillpipe_inner_diameter, cfg.drillpipe_elements))
    out.append(Section("collar", cfg.collar_length, cfg.collar_outer_diameter,
                       cfg.collar_inner_diameter, cfg.elements))
    return out


class FiniteElementModel:
    """Global M and K (all 6 DOFs per node) and the free-DOF set after boundary conditions."""

    def __init__(self, cfg: ModelConfig):
        self.cfg = cfg
        self.sections = sections_of(cfg)
        self.node_x = self._mesh()
        self.elements = self._elements()

    # --- mesh -------------------------------------------------------------------------------
    def _mesh(self) -> np.ndarray:
        """Node positions [m], measured down from the top, uniform within each section."""
        xs, x0 = [0.0], 0.0
        for sec in self.sections:
            h = sec.length / sec.elements
            xs.extend(x0 + i * h for i in range(1, sec.elements + 1))
            x0 += sec.length
        return np.array(xs)

    @property
    def n_nodes(self) -> int:
        return len(self.node_x)

    @property
    def n_dofs(self) -> int:
        return DOFS_PER_NODE * self.n_nodes

    @property
    def total_length(self) -> float:
        return float(self.node_x[-1])

    @property
    def collar_top_node(self) -> int:
        return self.n_nodes - 1 - self.cfg.elements

    @property
    def collar_top_x(self) -> float:
        return float(self.node_x[self.collar_top_node])

    @property
    def midspan_x(self) -> float:
        return self.collar_top_x + 0.5 * self.cfg.collar_length

    @property
    def stabilizer_x(self) -> tuple[float, float]:
        """Positions of the upper and lower stabilizer [m]."""
        return self.collar_top_x, float(self.node_x[-1])

    # --- elements -----------------------------------------------------------------------------
    def _elements(self) -> list[TimoshenkoBeamElement]:
        cfg, out = self.cfg, []
        weights_below = self._weight_below_nodes()
        node = 0
        for sec in self.sections:
            ks = (cowper_shear_coefficient(sec.outer_diameter, sec.inner_diameter, cfg.poisson_ratio)
                  if cfg.shear_coefficient == "cowper" else 0.0)
            for _ in range(sec.elements):
                top, bottom = weights_below[node], weights_below[node + 1]
                if cfg.gravity_tension == "element_top":
                    bottom = top
                out.append(TimoshenkoBeamElement(
                    length=float(self.node_x[node + 1] - self.node_x[node]),
                    outer_diameter=sec.outer_diameter, inner_diameter=sec.inner_diameter,
                    youngs_modulus=cfg.youngs_modulus, shear_modulus=cfg.shear_modulus,
                    density=cfg.density, shear_coefficient=ks, rotary_inertia=cfg.rotary_inertia,
                    tension_start=top, tension_end=bottom))
                node += 1
        return out

    def _weight_below_nodes(self) -> np.ndarray:
        """Weight of the string below each node [N]: the gravity tension F_G there."""
        weights = np.zeros(self.n_nodes)
        node = 0
        segment_weights = []
        for sec in self.sections:
            h = sec.length / sec.elements
            segment_weights += [self.cfg.density * sec.area * h * self.cfg.gravity] * sec.elements
            node += sec.elements
        weights[:-1] = np.cumsum(segment_weights[::-1])[::-1]
        return weights

    def gravity_tension_at_nodes(self) -> np.ndarray:
        """F_G at every node [N] (true weight below; independent of the discretisation choice)."""
        return self._weight_below_nodes()

    # --- global matrices --------------------------------------------------------------------
    @cached_property
    def mass_matrix(self) -> np.ndarray:
        """Global consistent mass matrix over all DOFs (before boundary conditions)."""
        return self._assemble(lambda e: e.mass_matrix())

    @cached_property
    def stiffness_matrix(self) -> np.ndarray:
        """Global stiffness matrix over all DOFs, stress stiffening included."""
        return self._assemble(lambda e: e.stiffness_matrix())

    def _assemble(self, element_matrix) -> np.ndarray:
        out = np.zeros((self.n_dofs, self.n_dofs))
        for i, element in enumerate(self.elements):
            s = slice(DOFS_PER_NODE * i, DOFS_PER_NODE * (i + 2))
            out[s, s] += element_matrix(element)
        return out

    def dof(self, node: int, component: int) -> int:
        """Global index of DOF ``component`` (U1..THETA3) of ``node``."""
        return DOFS_PER_NODE * node + component

    @cached_property
    def fixed_dofs(self) -> list[int]:
        """DOFs removed by the boundary conditions."""
        if self.cfg.has_drillpipe:
            return [self.dof(0, c) for c in range(DOFS_PER_NODE)]
        return [self.dof(0, U1), self.dof(0, THETA1)]

    @cached_property
    def free_dofs(self) -> np.ndarray:
        fixed = set(self.fixed_dofs)
        return np.array([d for d in range(self.n_dofs) if d not in fixed])

    @cached_property
    def free_mass(self) -> np.ndarray:
        f = self.free_dofs
        return self.mass_matrix[np.ix_(f, f)]

    @cached_property
    def free_stiffness(self) -> np.ndarray:
        f = self.free_dofs
        return self.stiffness_matrix[np.ix_(f, f)]

    def free_dofs_of(self, components: tuple[int, ...]) -> np.ndarray:
        """Positions within the free-DOF vector of the given DOF components at every node."""
        comps = set(components)
        return np.array([i for i, d in enumerate(self.free_dofs) if d % DOFS_PER_NODE in comps])

    # --- point interpolation ------------------------------------------------------------------
    def lateral_point_matrix(self, x: float) -> np.ndarray:
        """2 x n_free matrix giving (u2, u3) [m] at position x [m] from the free-DOF vector.

        Uses the element's own shape functions, so it is exact at nodes and consistent with the
        element's work-equivalent load vector (a point force F at x has nodal loads P^T F).
        """
        if not 0.0 <= x <= self.total_length * (1 + 1e-12):
            raise ValueError(f"x: {x} m lies outside the string (0..{self.total_length} m)")
        i = int(np.clip(np.searchsorted(self.node_x, x, side="right") - 1, 0, len(self.elements) - 1))
        element = self.elements[i]
        xi = (x - self.node_x[i]) / element.length
        n_v = element.shape_functions(xi)[0]
        full = np.zeros((2, self.n_dofs))
        base = DOFS_PER_NODE * i
        for k, (offset, comp) in enumerate([(0, U2), (0, THETA3), (1, U2), (1, THETA3)]):
            full[0, base + DOFS_PER_NODE * offset + comp] = n_v[k]
        for k, (offset, comp, sign) in enumerate([(0, U3, 1.0), (0, THETA2, -1.0), (1, U3, 1.0), (1, THETA2, -1.0)]):
            full[1, base + DOFS_PER_NODE * offset + comp] = sign * n_v[k]
        return full[:, self.free_dofs]
