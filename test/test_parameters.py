import pytest
import yaml

from hydrodrive_ros.parameters import (
    DEFAULT_CONFIG,
    ParameterError,
    PlantEffects,
    WheelParams,
    load_system,
    model_from_mapping,
    system_from_mapping,
)


def test_default_config_has_table1(system):
    assert system.wheel_names == ["wheel_1", "wheel_2", "wheel_3", "wheel_4"]
    assert system.wheels["wheel_3"] == WheelParams(K=0.164, a=0.769, backlash=0.587, delay=0.1, k_noise=0.039)
    assert system.sample_time == 0.1
    assert system.control.k_i_stiff == 0.16 and system.control.k_i_soft == 0.04
    assert system.control.epsilon == 0.005
    assert system.encoder.pulse_length == pytest.approx(4.7 / 2500)


@pytest.mark.parametrize(
    ("key", "value", "needle"),
    [
        ("a", 1.0, "wheel.a: 1.0 is outside the allowed range (0, 1)"),
        ("a", 0.0, "(0, 1)"),
        ("K", -0.1, "wheel.K: -0.1 is outside the allowed range (0, 10]"),
        ("backlash", -0.01, "wheel.backlash"),
        ("k_noise", "lots", "wheel.k_noise: expected a number"),
        ("a", float("nan"), "wheel.a"),
    ],
)
def test_bad_wheel_values_name_key_and_range(key, value, needle):
    data = {"K": 0.162, "a": 0.724, "backlash": 0.719}
    data[key] = value
    with pytest.raises(ParameterError) as err:
        WheelParams.from_mapping(data, "wheel")
    assert needle in str(err.value)


def test_unknown_and_missing_keys():
    with pytest.raises(ParameterError, match=r"wheel\.gain: unknown key"):
        WheelParams.from_mapping({"K": 0.1, "a": 0.5, "backlash": 0.1, "gain": 2}, "wheel")
    with pytest.raises(ParameterError, match=r"missing key\(s\) backlash"):
        WheelParams.from_mapping({"K": 0.1, "a": 0.5}, "wheel")


def test_effect_bounds():
    assert PlantEffects.from_mapping({"deadzone": 0.1}, "fx").deadzone == 0.1
    with pytest.raises(ParameterError, match=r"fx\.deadzone: 1 is outside the allowed range \[0, 1\)"):
        PlantEffects.from_mapping({"deadzone": 1}, "fx")
    assert not PlantEffects().any and PlantEffects(rate_limit=2.0).any


def test_system_errors_name_the_wheel(tmp_path):
    good = yaml.safe_load(DEFAULT_CONFIG.read_text())["/**"]["ros__parameters"]
    bad = dict(good, wheel_names=["wheel_1", "wheel_9"])
    with pytest.raises(ParameterError, match="wheel_9: wheel listed in wheel_names has no parameters"):
        system_from_mapping(bad)
    path = tmp_path / "broken.yaml"
    path.write_text("a: [unclosed")
    with pytest.raises(ParameterError, match="not valid YAML"):
        load_system(path)


def test_dead_steps_keeps_eq1_sample():
    wheel = WheelParams(K=0.16, a=0.7, backlash=0.7, delay=0.1)
    assert wheel.dead_steps(0.1, 0.1) == 0
    assert WheelParams(K=0.16, a=0.7, backlash=0.7, delay=0.3).dead_steps(0.1, 0.1) == 2
    assert WheelParams(K=0.16, a=0.7, backlash=0.7, delay=0.3).dead_steps(0.01, 0.1) == 20


def test_model_file_mapping_round_trip():
    model = model_from_mapping({"K": 0.16, "a": 0.7, "backlash": 0.6, "deadzone": 0.05}, "m", frozenset({"deadzone"}))
    assert model.effects == {"deadzone": 0.05}
    assert model.to_mapping()["deadzone"] == 0.05 and model.to_mapping()["delay"] == 0.1
    with pytest.raises(ParameterError, match=r"m\.wobble: unknown model key"):
        model_from_mapping({"K": 0.16, "a": 0.7, "backlash": 0.6, "wobble": 1}, "m", frozenset())


@pytest.mark.parametrize("text,needle", [
    (b"/**: 5\n", "'/**: ros__parameters' must be a mapping"),
    (b"/**:\n  ros__parameters:\n", "'/**: ros__parameters' must be a mapping of parameters, got None"),
    (b"\x80\x81", "not UTF-8 text (byte 0x80 at offset 0)"),
    (b"@", "line 1, column 1: not valid YAML"),
    (b"sample_time: 0.1\nwheel_names: [w, w]\nw: {K: 0.1, a: 0.5, backlash: 0.1}\n", "names a wheel twice"),
    (b"sample_time: 0.1\nwheel_names: [w]\nw: {K: 0.1, a: 0.5, backlash: 0.1, 1: 2, x: 3}\n", "w.1: unknown key"),
    (b"sample_time: 0.1\nwheel_names: [w]\nw: {K: 1" + b"0" * 400 + b", a: 0.5, backlash: 0.1}\n",
     "w.K: an integer of 401 digits is outside the allowed range"),
])
def test_bad_files_are_one_line_errors(tmp_path, text, needle):
    """Regressions (fuzz, issue 9): these raised AttributeError, TypeError, OverflowError,
    UnicodeDecodeError, a multi-line message, or loaded two wheels as one."""
    path = tmp_path / "config.yaml"
    path.write_bytes(text)
    with pytest.raises(ParameterError) as err:
        load_system(path)
    assert needle in str(err.value) and "\n" not in str(err.value)
