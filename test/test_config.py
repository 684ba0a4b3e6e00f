"""ModelConfig: Table 3.1 defaults, derived quantities, validation, JSON and --set overrides."""
from __future__ import annotations

import dataclasses
import json

import pytest

from drillstring_sim.dynamics import forces
from drillstring_sim.model.config import (DRAG_LAW_CHOICES, FRICTION_VELOCITY_CHOICES,
                                          GRAVITY_TENSION_CHOICES, SHEAR_COEFFICIENT_CHOICES, TOP_DRIVE_CHOICES, ModelConfig,
                                          apply_overrides, coerce_field, field_names, field_type, parse_bool)

# Thesis Table 3.1 (and §3.1: 2 % damping -> beta = 0.02 s, alpha = 0; §4.1: 10 elements and
# 10 modes).  The drillpipe (100 m) is only attached for the Fig. 4.6 comparison, so the default
# model has none.
TABLE_3_1 = {
    "drillpipe_outer_diameter": 0.1016,
    "drillpipe_inner_diameter": 0.0848,
    "youngs_modulus": 2.1e11,
    "density": 7850.0,
    "collar_outer_diameter": 0.2286,
    "collar_inner_diameter": 0.0762,
    "collar_length": 23.0,
    "clearance": 0.0254,
    "mud_density": 1500.0,
    "drag_coefficient": 1.0,
    "imbalance_mass": 6587.0,
    "eccentricity": 0.0127,
    "wellbore_stiffness": 1.0e8,
    "friction_coefficient": 0.2,
    "stabilizer_damping": 300.0,
    "rayleigh_alpha": 0.0,
    "rayleigh_beta": 0.02,
    "elements": 10,
    "modes": 10,
    "drillpipe_length": 0.0,
}


@pytest.mark.parametrize("name, value", sorted(TABLE_3_1.items()))
def test_defaults_equal_table_3_1(name, value):
    assert getattr(ModelConfig(), name) == value
    assert type(getattr(ModelConfig(), name)) is field_type(name)


def test_default_model_has_every_force_of_section_2_2_at_table_3_1_values():
    # The force parameters the kernels see: imbalance m_e e0, drag c_f, the wall's k_b and mu
    # (Table 3.1), the drag law -c_f |v| v and friction signed by the whirl speed (thesis §2.2).
    p = forces.force_parameters(ModelConfig())
    assert p[forces.P_IMBALANCE] == pytest.approx(6587.0 * 0.0127, rel=5e-4)
    assert p[forces.P_DRAG] == pytest.approx(1500.0 * 1.0 * 0.2286 * 23.0 / 2.0, rel=1e-12)
    assert p[forces.P_WELL_STIFFNESS] == 1.0e8 and p[forces.P_FRICTION] == 0.2
    assert p[forces.P_DRAG_PRINTED] == 0.0 and p[forces.P_FRICTION_SLIP] == 0.0


def test_derived_quantities_against_independent_values():
    cfg = ModelConfig()
    # steel, E = 210 GPa and nu = 0.3: G = 80.8 GPa (handbook value)
    assert cfg.shear_modulus == pytest.approx(80.77e9, rel=1e-3)
    # Table 3.1's imbalance "drill collar mass" m_e = 6587 kg is the collar's rho A L
    assert cfg.collar_mass == pytest.approx(6587.0, rel=5e-4)
    # c_f (Eq. 2.7) is linear in the mud density and vanishes without mud
    assert cfg.replace(mud_density=3000.0).fluid_damping_coefficient == pytest.approx(
        2 * cfg.fluid_damping_coefficient, rel=1e-15)
    assert cfg.replace(mud_density=0.0).fluid_damping_coefficient == 0.0
    assert ModelConfig(drillpipe_length=100.0).has_drillpipe


# --- JSON -----------------------------------------------------------------------------------
def test_json_round_trip_of_defaults_is_exact():
    cfg = ModelConfig()
    text = cfg.to_json()
    assert json.loads(text) == cfg.to_dict()
    assert list(json.loads(text)) == field_names()
    back = ModelConfig.from_json(text)
    assert back == cfg
    assert back.to_json() == text
    assert ModelConfig.from_json(cfg.to_json(indent=None)) == cfg


def _changed_value(name, value):
    """A different, valid value of the field's own type (awkward floats on purpose)."""
    kind = field_type(name)
    if kind is bool:
        return not value
    if kind is int:
        return value + 3
    if kind is str:
        choices = {"gravity_tension": GRAVITY_TENSION_CHOICES, "drag_law": DRAG_LAW_CHOICES,
                   "friction_velocity": FRICTION_VELOCITY_CHOICES,
                   "shear_coefficient": SHEAR_COEFFICIENT_CHOICES, "top_drive": TOP_DRIVE_CHOICES}[name]
        return next(c for c in choices if c != value)
    return value * 0.9 if value else 0.1 + 0.2     # e.g. 0.20574000000000002, 0.30000000000000004


@pytest.mark.parametrize("name", field_names())
def test_json_round_trip_after_replacing_each_field(name):
    base = ModelConfig()
    new_value = _changed_value(name, getattr(base, name))
    cfg = base.replace(**{name: new_value})
    assert getattr(cfg, name) == new_value and cfg != base
    back = ModelConfig.from_json(cfg.to_json())
    assert back == cfg
    assert getattr(back, name) == new_value
    assert type(getattr(back, name)) is field_type(name)


def test_json_round_trip_with_every_field_changed():
    base = ModelConfig()
    cfg = base.replace(**{n: _changed_value(n, getattr(base, n)) for n in field_names()})
    assert all(getattr(cfg, n) != getattr(base, n) for n in field_names())
    assert ModelConfig.from_json(cfg.to_json()) == cfg
    assert ModelConfig.from_json(cfg.to_json()).to_json() == cfg.to_json()


def test_from_dict_coerces_strings_and_accepts_partial_dicts():
    cfg = ModelConfig.from_dict({"elements": "12", "collar_length": "20.5", "drag": "off",
                                 "contact": 0, "gravity_tension": "exact"})
    assert cfg.elements == 12 and type(cfg.elements) is int
    assert cfg.collar_length == 20.5
    assert cfg.drag is False and cfg.contact is False
    assert cfg.gravity_tension == "exact"
    assert cfg.clearance == 0.0254      # untouched fields keep their defaults
    assert ModelConfig.from_dict({"elements": 12.0}).elements == 12


def test_replace_returns_validated_copy():
    base = ModelConfig()
    cfg = base.replace(collar_length=20, modes="12")
    assert cfg.collar_length == 20.0 and type(cfg.collar_length) is float
    assert cfg.modes == 12
    assert base.collar_length == 23.0 and base.modes == 10      # frozen original unchanged
    with pytest.raises(dataclasses.FrozenInstanceError):
        base.collar_length = 1.0


# --- validation -----------------------------------------------------------------------------
INVALID = [
    ("collar_inner_diameter", {"collar_inner_diameter": 0.2286}),           # ID == OD
    ("collar_inner_diameter", {"collar_inner_diameter": 0.3}),              # ID > OD
    ("drillpipe_inner_diameter", {"drillpipe_inner_diameter": 0.2}),
    ("collar_length", {"collar_length": 0.0}),
    ("collar_length", {"collar_length": -23.0}),
    ("collar_length", {"collar_length": float("nan")}),
    ("collar_length", {"collar_length": float("inf")}),
    ("eccentricity", {"eccentricity": float("nan")}),
    ("imbalance_mass", {"imbalance_mass": -1.0}),
    ("clearance", {"clearance": 0.0}),
    ("clearance", {"clearance": -0.01}),
    ("elements", {"elements": 0}),
    ("modes", {"modes": 0}),
    ("modes", {"modes": 45}),                       # 4 (10 + 1) = 44 lateral modes exist
    ("modes", {"elements": 4, "modes": 21}),        # 4 (4 + 1) = 20
    ("poisson_ratio", {"poisson_ratio": 0.5}),
    ("rtol", {"rtol": 1.0}),
    ("max_step_fraction", {"max_step_fraction": 1.5}),
    ("friction_coefficient", {"friction_coefficient": -0.1}),
    ("gravity", {"gravity": -9.81}),
    ("gravity_tension", {"gravity_tension": "middle"}),
    ("shear_coefficient", {"shear_coefficient": "timoshenko"}),
    ("drag", {"drag": "true"}),                     # direct construction: no coercion
    ("elements", {"elements": 10.0}),
    ("collar_length", {"collar_length": True}),
    ("collar_length", {"collar_length": "23"}),
]


@pytest.mark.parametrize("name, kwargs", INVALID, ids=[f"{n}-{i}" for i, (n, _) in enumerate(INVALID)])
def test_invalid_values_raise_value_error_starting_with_field_name(name, kwargs):
    with pytest.raises(ValueError) as err:
        ModelConfig(**kwargs)
    assert str(err.value).startswith(name + ":"), str(err.value)


def test_largest_valid_mode_count_is_accepted():
    assert ModelConfig(modes=44).modes == 44
    assert ModelConfig(elements=4, modes=20).modes == 20


@pytest.mark.parametrize("bad", ["maybe", "2", "", "tru", "none"])
def test_bad_bool_strings_raise(bad):
    with pytest.raises(ValueError) as err:
        ModelConfig.from_dict({"drag": bad})
    assert str(err.value).startswith("drag:")
    with pytest.raises(ValueError) as err:
        apply_overrides(ModelConfig(), [f"friction={bad}"])
    assert str(err.value).startswith("friction:")


@pytest.mark.parametrize("text, expected", [("true", True), ("True", True), ("1", True), ("yes", True),
                                            ("on", True), (" false ", False), ("0", False),
                                            ("no", False), ("OFF", False)])
def test_bool_strings(text, expected):
    assert parse_bool(text) is expected
    assert coerce_field("drag", text) is expected


@pytest.mark.parametrize("name, value", [("elements", "12.5"), ("elements", 12.5), ("elements", True),
                                         ("collar_length", "long"), ("collar_length", False),
                                         ("modes", "ten")])
def test_uncoercible_values_raise_naming_the_field(name, value):
    with pytest.raises(ValueError) as err:
        coerce_field(name, value)
    assert str(err.value).startswith(name + ":")
    with pytest.raises(ValueError) as err:
        ModelConfig.from_dict({name: value})
    assert str(err.value).startswith(name + ":")


def test_nan_from_string_is_rejected():
    with pytest.raises(ValueError) as err:
        ModelConfig.from_dict({"clearance": "nan"})
    assert str(err.value).startswith("clearance:")


def test_unknown_fields_are_rejected_and_named():
    with pytest.raises(ValueError) as err:
        ModelConfig.from_dict({"elements": 10, "colar_length": 20.0, "bogus": 1})
    # the message names both unknown fields (it begins "unknown configuration field(s): ...",
    # since there is no valid field name to lead with)
    assert "colar_length" in str(err.value) and "bogus" in str(err.value)
    assert "unknown" in str(err.value)
    with pytest.raises(ValueError) as err:
        ModelConfig.from_json('{"colar_length": 20.0}')
    assert "colar_length" in str(err.value)
    with pytest.raises(ValueError) as err:
        apply_overrides(ModelConfig(), ["colar_length=20"])
    assert "colar_length" in str(err.value)


# --- --set overrides ------------------------------------------------------------------------
def test_apply_overrides():
    cfg = apply_overrides(ModelConfig(), ["drag=false", "elements=12", "friction_coefficient=0.1"])
    assert cfg.drag is False
    assert cfg.elements == 12 and type(cfg.elements) is int
    assert cfg.friction_coefficient == 0.1
    # everything else is untouched
    base = ModelConfig().to_dict()
    changed = {k for k, v in cfg.to_dict().items() if v != base[k]}
    assert changed == {"drag", "elements", "friction_coefficient"}


def test_apply_overrides_last_wins_and_strips_whitespace():
    cfg = apply_overrides(ModelConfig(), [" clearance = 0.03 ", "clearance=0.04", "gravity_tension=exact"])
    assert cfg.clearance == 0.04
    assert cfg.gravity_tension == "exact"
    # only the first '=' splits NAME from VALUE; the rest is the (here invalid) value
    with pytest.raises(ValueError) as err:
        apply_overrides(ModelConfig(), ["drag_law=velocity_squared=1"])
    assert str(err.value).startswith("drag_law:")


def test_apply_overrides_errors():
    with pytest.raises(ValueError) as err:
        apply_overrides(ModelConfig(), ["elements"])
    assert "NAME=VALUE" in str(err.value)
    with pytest.raises(ValueError) as err:
        apply_overrides(ModelConfig(), ["elements=0"])
    assert str(err.value).startswith("elements:")
    # validation sees the combination: 12 elements allow 52 modes, 10 only 44
    assert apply_overrides(ModelConfig(), ["elements=12", "modes=52"]).modes == 52
    with pytest.raises(ValueError) as err:
        apply_overrides(ModelConfig(), ["modes=52"])
    assert str(err.value).startswith("modes:")
