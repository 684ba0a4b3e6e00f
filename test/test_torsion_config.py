"""The torsion fields of ModelConfig (issue 20): defaults, JSON round trip, errors naming the field."""
import pytest

from drillstring_sim.model.config import ModelConfig, bit_friction
from drillstring_sim.torsion.bit_friction import BitFriction


def test_defaults_are_the_thesis_model_and_the_nlc_bit():
    cfg = ModelConfig()
    assert cfg.torsional_modes == 0 and cfg.top_drive == "kinematic"
    assert bit_friction(cfg) == BitFriction()  # one definition of the law's defaults


def test_json_round_trip_of_the_torsion_fields():
    cfg = ModelConfig().replace(torsional_modes=3, top_drive="inertia", top_drive_inertia_kg_m2=1234.5,
                                top_drive_kp=1.5e4, top_drive_ki=3e3, wob_n=1.2e5, mu_sb=0.9, stick_band_rad_s=1e-4)
    back = ModelConfig.from_json(cfg.to_json())
    assert back == cfg and back.top_drive == "inertia" and back.wob_n == 1.2e5


@pytest.mark.parametrize("name, value", [
    ("wob_n", -1.0), ("stick_band_rad_s", 0.0), ("stick_band_rad_s", -1e-3), ("mu_sb", 0.4),
    ("top_drive", "soft"), ("torsional_modes", -1), ("top_drive_inertia_kg_m2", 0.0), ("top_drive_kp", -1.0),
    ("bit_radius_m", 0.0), ("v_f_rad_s", 0.0), ("torsional_damping_ratio", 1.0)])
def test_bad_value_error_names_the_field(name, value):
    with pytest.raises(ValueError, match=f"^{name}:"):
        ModelConfig().replace(**{name: value})


@pytest.mark.parametrize("name, value", [("torsional_modes", 3), ("top_drive", "inertia")])
def test_the_lateral_model_refuses_torsion_it_cannot_run(name, value):
    """The lateral simulator (sim_node, simulate, sweeps) spins kinematically: a torsional field
    is an error naming it and pointing at the coupled model, not silently ignored."""
    from drillstring_sim.dynamics.modal_system import ModalSystem
    with pytest.raises(ValueError, match=f"^{name}: the lateral model spins kinematically.*CoupledSystem"):
        ModalSystem.from_config(ModelConfig().replace(**{name: value}))
