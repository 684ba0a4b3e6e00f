"""The one typed, validated configuration of the drill-collar model.

Every physical and numerical choice of the model lives in :class:`ModelConfig`, with the
thesis's Table 3.1 values as defaults (Mongkolcheep 2009).  SI units throughout; the unit of
each field is in its comment.  A configuration is validated once, on construction, and
round-trips through JSON exactly (``ModelConfig.from_json(cfg.to_json()) == cfg``).

The names the thesis studies (``collar_length``, ``clearance``, ``friction_coefficient``,
``elements``, ``modes`` and the switches ``drag``, ``friction``, ``contact``) are the same in
JSON, on the command line (``--set NAME=VALUE``) and as ROS parameters.
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, fields
from typing import Any, Iterable

from drillstring_sim.torsion.bit_friction import BitFriction

#: Allowed values of the string-valued choices.
GRAVITY_TENSION_CHOICES = ("element_top", "exact")
DRAG_LAW_CHOICES = ("velocity_squared", "printed")
FRICTION_VELOCITY_CHOICES = ("whirl", "slip")
SHEAR_COEFFICIENT_CHOICES = ("cowper", "none")
#: "kinematic": the top turns at the imposed rpm (the thesis); "inertia": a top-drive inertia
#: driven by a PI speed controller with the rpm as set point.
TOP_DRIVE_CHOICES = ("kinematic", "inertia")
#: The bit friction law's fields: the names of ``drillstring_sim.torsion.bit_friction.BitFriction``
#: (one definition; ModelConfig validates them by constructing it).
BIT_FRICTION_FIELDS = ("wob_n", "bit_radius_m", "mu_cb", "mu_sb", "gamma_b", "v_f_rad_s", "stick_band_rad_s")


@dataclass(frozen=True)
class ModelConfig:
    """Drill collar between two stabilizers (optionally a drillpipe above it).

    Geometry is measured downward from the top of the modelled string: the drillpipe (when
    ``drillpipe_length > 0``) hangs from a cantilevered top, the collar hangs below it with a
    stabilizer at each of its ends.
    """

    # --- drill collar (BHA) section -------------------------------------------------------
    collar_length: float = 23.0             # m, L
    collar_outer_diameter: float = 0.2286   # m, D_c
    collar_inner_diameter: float = 0.0762   # m
    elements: int = 10                      # finite elements along the collar
    # --- optional drillpipe above the collar (0 m = no drillpipe, the thesis's default) ---
    drillpipe_length: float = 0.0           # m (thesis Fig. 4.6 uses 100 m)
    drillpipe_outer_diameter: float = 0.1016  # m
    drillpipe_inner_diameter: float = 0.0848  # m
    drillpipe_elements: int = 10            # finite elements along the drillpipe
    # --- material (steel, both sections) --------------------------------------------------
    youngs_modulus: float = 2.1e11          # Pa, E
    density: float = 7850.0                 # kg/m^3, rho
    poisson_ratio: float = 0.3              # -, gives G = E / (2 (1 + nu))
    shear_coefficient: str = "cowper"       # Cowper's hollow-circle k_s (Timoshenko), or "none" (no shear: Rayleigh beam)
    rotary_inertia: bool = True             # rotary inertia of the sections; off with shear "none": Euler-Bernoulli
    # --- gravity and stress stiffening ----------------------------------------------------
    gravity: float = 9.81                   # m/s^2
    gravity_tension: str = "element_top"    # "element_top" (thesis, reproduces Table 4.1) or "exact"
    # --- modal reduction and structural damping -------------------------------------------
    modes: int = 10                         # retained lateral modes N_r (both planes together)
    rayleigh_alpha: float = 0.0             # 1/s, C = alpha M + beta K
    rayleigh_beta: float = 0.02             # s
    # --- imbalance ------------------------------------------------------------------------
    imbalance: bool = True
    imbalance_mass: float = 6587.0          # kg, m_e
    eccentricity: float = 0.0127            # m, e_0
    # --- drilling mud (quadratic drag at midspan) -----------------------------------------
    drag: bool = True
    mud_density: float = 1500.0             # kg/m^3, rho_f
    drag_coefficient: float = 1.0           # -, C_d
    drag_law: str = "velocity_squared"      # "velocity_squared": -c_f |v| v;  "printed": Eq. 2.6, -c_f |x| v
    # --- stabilizers ----------------------------------------------------------------------
    stabilizer_damping: float = 300.0       # N s/m, c_d at each stabilizer
    contact: bool = True
    clearance: float = 0.0254               # m, s_0
    wellbore_stiffness: float = 1.0e8       # N/m, k_b
    friction: bool = True
    friction_coefficient: float = 0.2       # -, mu_b
    friction_velocity: str = "whirl"        # "whirl" (thesis Eq. 2.10) or "slip" (r w + R Omega)
    friction_whirl_scale: float = 0.05      # rad/s, tanh regularisation of sign(whirl speed)
    friction_slip_scale: float = 0.005      # m/s, tanh regularisation of sign(slip velocity)
    stabilizer_radius: float = 0.1143       # m, radius of the stabilizer blades (slip velocity only)
    # --- torsion (issue 20; defaults = the thesis's kinematic spin, which ignores them) ------
    # Ranges in the ROS descriptors (ros/sim_parameters.py); sources in drillstring_sim.torsion.
    torsional_modes: int = 0                # -, retained elastic torsional modes N_t, 0..40 (0 = kinematic spin)
    torsional_damping_ratio: float = 0.02   # -, [0, 1): damping ratio of the first torsional mode (top fixed), C = beta K (a design value)
    top_drive: str = "kinematic"            # "kinematic" (imposed rpm) or "inertia" (J_td + PI speed loop)
    top_drive_inertia_kg_m2: float = 930.0  # kg m^2, > 0, J_td (NL&C 2007 rotary table J_1 = 930)
    top_drive_kp: float = 2.0e4             # N m s/rad, >= 0, PI proportional gain (Jansen & van den Steen 1995 PI form)
    top_drive_ki: float = 1.0e4             # N m/rad, >= 0, PI integral gain
    # bit: T_b = wob_n bit_radius_m mu_b(w), mu_b = mu_cb + (mu_sb - mu_cb) exp(-gamma_b |w| / v_f)
    # (Navarro-Lopez & Cortes 2007; defaults theirs, a 12 1/4 in bit); validated by BitFriction.
    wob_n: float = 97_347.0                 # N, >= 0, weight on bit
    bit_radius_m: float = 0.155575          # m, > 0, R_b
    mu_cb: float = 0.5                      # -, > 0, Coulomb (high-speed) bit friction
    mu_sb: float = 0.8                      # -, >= mu_cb, static bit friction
    gamma_b: float = 0.9                    # -, >= 0, velocity-weakening rate
    v_f_rad_s: float = 1.0                  # rad/s, > 0, reference speed of the weakening
    stick_band_rad_s: float = 1.0e-6        # rad/s, > 0, Karnopp band D_v
    # --- time integration -----------------------------------------------------------------
    rtol: float = 2.0e-5                    # -, local error tolerance relative to the largest modal displacement/velocity
    atol: float = 1.0e-8                    # sqrt(kg) m and sqrt(kg) m/s (modal units), absolute error floor
    max_step_fraction: float = 0.1          # -, max step = fraction of the shortest retained/contact period
    steps_per_revolution: int = 16          # -, max step is also at most one revolution / this

    # ------------------------------------------------------------------------------------
    def __post_init__(self) -> None:
        validate(self)

    # --- derived quantities (SI) ----------------------------------------------------------
    @property
    def shear_modulus(self) -> float:
        """G [Pa] of an isotropic material."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def collar_area(self) -> float:
        """Cross-section area of the collar [m^2]."""
        return annulus_area(self.collar_outer_diameter, self.collar_inner_diameter)

    @property
    def collar_mass(self) -> float:
        """rho A L of the collar [kg]."""
        return self.density * self.collar_area * self.collar_length

    @property
    def fluid_damping_coefficient(self) -> float:
        """c_f = rho_f C_d D_c L / 2 [kg/m] (thesis Eq. 2.7)."""
        return (self.mud_density * self.drag_coefficient * self.collar_outer_diameter
                * self.collar_length / 2.0)

    @property
    def has_drillpipe(self) -> bool:
        return self.drillpipe_length > 0.0

    @property
    def coupled(self) -> bool:
        """The coupled lateral-torsional model (``torsional_modes`` > 0), not the lateral one
        spinning kinematically at the imposed rpm."""
        return self.torsional_modes > 0

    # --- serialisation --------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent, sort_keys=False)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "ModelConfig":
        unknown = set(data) - set(field_names())
        if unknown:
            raise ValueError(f"unknown configuration field(s): {', '.join(sorted(unknown))}")
        return cls(**{name: coerce_field(name, value) for name, value in data.items()})

    @classmethod
    def from_json(cls, text: str) -> "ModelConfig":
        return cls.from_dict(json.loads(text))

    def replace(self, **changes: Any) -> "ModelConfig":
        """A validated copy with some fields changed (values coerced to the field types)."""
        return ModelConfig.from_dict({**self.to_dict(), **changes})


#: Fields that do not enter the modal basis (frequencies and shapes): the force laws, the
#: structural damping (recomputed from the frequencies) and the time integration.  Every other
#: field is a basis field: changing it means a new eigenproblem (ModalSystem.with_config).
FORCE_AND_NUMERICS_FIELDS = (
    "rayleigh_alpha", "rayleigh_beta", "imbalance", "imbalance_mass", "eccentricity", "drag",
    "mud_density", "drag_coefficient", "drag_law", "stabilizer_damping", "contact", "clearance",
    "wellbore_stiffness", "friction", "friction_coefficient", "friction_velocity",
    "friction_whirl_scale", "friction_slip_scale", "stabilizer_radius", "rtol", "atol",
    "max_step_fraction", "steps_per_revolution")


def basis_changes(a: ModelConfig, b: ModelConfig) -> list[str]:
    """The basis fields (all but FORCE_AND_NUMERICS_FIELDS) in which a and b differ."""
    return [f.name for f in fields(ModelConfig)
            if f.name not in FORCE_AND_NUMERICS_FIELDS and getattr(a, f.name) != getattr(b, f.name)]


def bit_friction(cfg: ModelConfig) -> BitFriction:
    """The configuration's bit friction law (raises ValueError naming a bad field)."""
    return BitFriction(**{name: getattr(cfg, name) for name in BIT_FRICTION_FIELDS})


def annulus_area(outer_diameter: float, inner_diameter: float) -> float:
    """Area of a hollow circle [m^2]."""
    return math.pi / 4.0 * (outer_diameter ** 2 - inner_diameter ** 2)


def field_names() -> list[str]:
    return [f.name for f in fields(ModelConfig)]


def field_type(name: str) -> type:
    types = {f.name: f.type for f in fields(ModelConfig)}
    if name not in types:
        raise ValueError(f"unknown configuration field: {name}")
    return {"float": float, "int": int, "bool": bool, "str": str}[str(types[name])]


def coerce_field(name: str, value: Any) -> Any:
    """Convert ``value`` (possibly a command-line string) to the type of field ``name``.

    Raises ValueError naming the field when the value cannot be converted.
    """
    kind = field_type(name)
    try:
        if kind is bool:
            return parse_bool(value)
        if kind is int:
            if isinstance(value, bool):
                raise ValueError("boolean given")
            if isinstance(value, float) and not value.is_integer():
                raise ValueError("not an integer")
            return int(value)
        if kind is float:
            if isinstance(value, bool):
                raise ValueError("boolean given")
            return float(value)
        return str(value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name}: cannot use {value!r} as {kind.__name__} ({err})") from None


def parse_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in ("true", "1", "yes", "on"):
        return True
    if text in ("false", "0", "no", "off"):
        return False
    raise ValueError("expected true or false")


def apply_overrides(config: ModelConfig, assignments: Iterable[str]) -> ModelConfig:
    """Apply ``NAME=VALUE`` strings (the ``--set`` option) to a configuration."""
    changes: dict[str, Any] = {}
    for item in assignments:
        if "=" not in item:
            raise ValueError(f"--set expects NAME=VALUE, got {item!r}")
        name, value = item.split("=", 1)
        name = name.strip()
        changes[name] = coerce_field(name, value.strip())
    return config.replace(**changes)


# --- validation ------------------------------------------------------------------------------
_POSITIVE = ("collar_length", "collar_outer_diameter", "youngs_modulus", "density", "modes",
             "elements", "drillpipe_elements", "drillpipe_outer_diameter", "clearance",
             "wellbore_stiffness", "rtol", "atol", "max_step_fraction", "steps_per_revolution",
             "friction_whirl_scale", "friction_slip_scale", "stabilizer_radius",
             "top_drive_inertia_kg_m2")
_NON_NEGATIVE = ("torsional_modes", "torsional_damping_ratio", "top_drive_kp", "top_drive_ki",
                 "collar_inner_diameter", "drillpipe_length", "drillpipe_inner_diameter",
                 "gravity", "rayleigh_alpha", "rayleigh_beta", "imbalance_mass", "eccentricity",
                 "mud_density", "drag_coefficient", "stabilizer_damping", "friction_coefficient")
_CHOICES = {"gravity_tension": GRAVITY_TENSION_CHOICES, "drag_law": DRAG_LAW_CHOICES,
            "friction_velocity": FRICTION_VELOCITY_CHOICES,
            "shear_coefficient": SHEAR_COEFFICIENT_CHOICES, "top_drive": TOP_DRIVE_CHOICES}


def validate(cfg: ModelConfig) -> None:
    """Raise ValueError naming the first invalid field of ``cfg``."""
    for f in fields(cfg):
        value = getattr(cfg, f.name)
        expected = field_type(f.name)
        if expected is float and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise ValueError(f"{f.name}: expected a number, got {value!r}")
        if expected is float and not math.isfinite(value):
            raise ValueError(f"{f.name}: must be finite, got {value!r}")
        if expected is int and (isinstance(value, bool) or not isinstance(value, int)):
            raise ValueError(f"{f.name}: expected an integer, got {value!r}")
        if expected is bool and not isinstance(value, bool):
            raise ValueError(f"{f.name}: expected true or false, got {value!r}")
    for name in _POSITIVE:
        if not getattr(cfg, name) > 0:
            raise ValueError(f"{name}: must be > 0, got {getattr(cfg, name)!r}")
    for name in _NON_NEGATIVE:
        if not getattr(cfg, name) >= 0:
            raise ValueError(f"{name}: must be >= 0, got {getattr(cfg, name)!r}")
    for name, choices in _CHOICES.items():
        if getattr(cfg, name) not in choices:
            raise ValueError(f"{name}: must be one of {', '.join(choices)}, got {getattr(cfg, name)!r}")
    if not cfg.collar_inner_diameter < cfg.collar_outer_diameter:
        raise ValueError("collar_inner_diameter: must be smaller than collar_outer_diameter")
    if not cfg.drillpipe_inner_diameter < cfg.drillpipe_outer_diameter:
        raise ValueError("drillpipe_inner_diameter: must be smaller than drillpipe_outer_diameter")
    if not -1.0 < cfg.poisson_ratio < 0.5:
        raise ValueError(f"poisson_ratio: must be in (-1, 0.5), got {cfg.poisson_ratio!r}")
    if cfg.rtol >= 1.0:
        raise ValueError(f"rtol: must be < 1, got {cfg.rtol!r}")
    if cfg.torsional_damping_ratio >= 1.0:
        raise ValueError(f"torsional_damping_ratio: must be < 1, got {cfg.torsional_damping_ratio!r}")
    bit_friction(cfg)
    if cfg.max_step_fraction > 1.0:
        raise ValueError(f"max_step_fraction: must be <= 1, got {cfg.max_step_fraction!r}")
    # Two lateral planes x (u, theta) per free node; a drillpipe's clamped top node has none.
    max_modes = (4 * (cfg.elements + cfg.drillpipe_elements) if cfg.has_drillpipe
                 else 4 * (cfg.elements + 1))
    if cfg.modes > max_modes:
        raise ValueError(f"modes: at most {max_modes} lateral modes exist with these elements, "
                         f"got {cfg.modes}")
