from __future__ import annotations

import pytest
from pydantic import ValidationError

from magguide import ConfigError, default_params, load_params
from magguide.params import Params


def write(tmp_path, text):
    f = tmp_path / "cfg.toml"
    f.write_text(text)
    return f


def test_defaults_match_model_md(params):
    assert params.magnet.pole_area == 1.0e-3
    assert params.magnet.remanence == 1.25
    assert params.magnet.coercivity == 900e3
    assert params.magnet.height == 5e-3
    assert params.coil.turns == 200
    assert params.coil.resistance == 0.32
    assert params.amplifier.voltage_limit == 48
    assert params.amplifier.current_limit == 25
    assert params.gap.nominal == 3e-3
    assert params.gap.backup == 0.5e-3
    assert params.car.mass == 900
    assert tuple(params.car.inertia) == (696, 735, 255)
    assert tuple(params.car.center_of_gravity) == (0, 0, 0)
    assert params.geometry.rail_half_span == 0.65
    assert params.geometry.package_half_height == 1.4
    assert params.geometry.floor_height == -1.3
    assert params.torsion.stiffness == 1e6
    assert params.torsion.damping_ratio == 0.02
    assert params.controller.sample_rate == 10e3


def test_every_field_states_a_unit():
    for section in Params.model_fields.values():
        for name, field in section.annotation.model_fields.items():
            assert field.description and "[" in field.description, name


def test_toml_overrides_a_subset(tmp_path):
    p = load_params(write(tmp_path, "[car]\nmass = 1200.0\n[coil]\nturns = 300\n"))
    assert p.car.mass == 1200.0
    assert p.coil.turns == 300
    assert p.magnet == default_params().magnet


def test_parameters_are_frozen(params):
    with pytest.raises(ValidationError):
        params.car.mass = 1.0  # type: ignore[misc]


def test_temperature_lowers_remanence():
    p = default_params().with_overrides({"magnet": {"temperature": 70.0}})
    assert p.magnet.effective_remanence == pytest.approx(1.25 * (1 - 0.0012 * 50))


@pytest.mark.parametrize(
    ("toml", "expected"),
    [
        ("[magnet]\npole_area = 0.0", "magnet.pole_area"),
        ("[magnet]\npole_area = -1e-3", "magnet.pole_area"),
        ("[coil]\nturns = 0", "coil.turns"),
        ("[coil]\nresistance = -0.1", "coil.resistance"),
        ("[car]\nmass = 0", "car.mass"),
        ("[car]\ninertia = [696, 0, 255]", "car.inertia"),
        ("[car]\ninertia = [[1, 0, 0], [0, 1, 2], [0, 2, 1]]", "positive definite"),
        ("[gap]\nnominal = 0.0", "gap.nominal"),
        ("[gap]\nnominal = 0.05", "gap.nominal"),
        ("[gap]\nbackup = 3e-3", "gap.backup"),
        ("[magnet]\nremanence = 0.0", "magnet.remanence"),
        ("[magnet]\ncoercivity = -5.0", "magnet.coercivity"),
        ("[car]\nmas = 3", "unknown key 'car.mas'"),
        ("[cars]\nmass = 3", "unknown section 'cars'"),
        ("[coil]\nturns = 'many'", "coil.turns"),
        ("[car\nmass = 3", "not valid TOML"),
    ],
)
def test_bad_input_is_one_line_naming_the_field(tmp_path, toml, expected):
    with pytest.raises(ConfigError) as info:
        load_params(write(tmp_path, toml))
    message = str(info.value)
    assert expected in message
    assert "\n" not in message


def test_missing_file():
    with pytest.raises(ConfigError, match="not found"):
        load_params("/nonexistent/magguide.toml")


@pytest.mark.parametrize(
    "overrides",
    [
        {"magnet": {"temperature": 71.25}},
        {"magnet": {"temperature": -20.0, "remanence": 1.3}, "car": {"mass": 1000.0}},
        {"controller": {"sample_rate": 5e3}},
        {"car": {"inertia": [[700.0, 1.0, 0.0], [1.0, 735.0, 0.0], [0.0, 0.0, 255.0]]}},
        {"sensors": {"accelerometers": {"axes": ["x"]}}},  # nested: the full path
        {},
    ],
)
def test_with_overrides_fast_path_equals_the_full_validation(params, overrides):
    """Validating only the changed sections gives the Params the full validation gives."""
    from magguide.params import _deep_merge, params_from_dict

    try:
        full = params_from_dict(_deep_merge(params.model_dump(), overrides))
    except ConfigError as exc:
        with pytest.raises(ConfigError) as got:
            params.with_overrides(overrides)
        assert str(got.value) == str(exc)
        return
    fast = params.with_overrides(overrides)
    assert fast == full and fast.model_dump() == full.model_dump()


@pytest.mark.parametrize(
    "overrides",
    [
        {"magnet": {"temperature": 500.0}},
        {"magnet": {"temperatur": 50.0}},
        {"magnet": {"temperature": True}},
        {"magnet": {"temperature": float("nan")}},
        {"magnet": {"temperature": 200.0, "remanence_temperature_coefficient": -0.01}},
        {"gap": {"backup": 3.5e-3}},  # a check of the whole set
        {"car": {"center_of_gravity": [5.0, 0.0, 0.0]}},
        {"nosuch": {"a": 1.0}},
        {"car": 5.0},
    ],
)
def test_with_overrides_fast_path_fails_with_the_full_messages(params, overrides):
    from magguide.params import _deep_merge, params_from_dict

    with pytest.raises(ConfigError) as full:
        params_from_dict(_deep_merge(params.model_dump(), overrides))
    with pytest.raises(ConfigError) as fast:
        params.with_overrides(overrides)
    assert str(fast.value) == str(full.value)
