import json

import pytest

from hydrodrive_ros.cli import main


def test_analyze_writes_json_and_pngs(tmp_path, capsys):
    out = tmp_path / "analysis.json"
    plots = tmp_path / "plots"
    assert main(["analyze", "--quick", "--wheel", "1", "--json", str(out), "--plots", str(plots)]) == 0
    data = json.loads(out.read_text())
    for key in ("margin_gain", "limit_cycle_rad_s", "bode", "describing_function", "closed_loop"):
        assert key in data
    # the --quick search (0.1 grid, one realisation): margin and limit cycle as test_margin.py pins them
    assert data["margin_gain"] == pytest.approx(1.9, abs=0.05)
    assert data["limit_cycle_rad_s"] == pytest.approx(2.68, abs=0.1)
    assert set(data["bode"]) >= {"omega_rad_s", "gain_db", "phase_deg"}
    for variant in ("stiff", "soft", "three_mode"):
        assert set(data["closed_loop"][variant]) >= {"iae_m", "sign_changes", "limit_cycle"}
    for name in ("describing_function", "margin", "bode", "comparison"):
        png = plots / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    captured = capsys.readouterr()
    assert "margin gain" in captured.out and "analyze:" in captured.err


def test_bad_wheel_is_a_one_line_user_error(capsys):
    assert main(["analyze", "--wheel", "7"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--wheel" in err and "wheel_1" in err


@pytest.mark.parametrize("rpm", ["0", "-5"])
def test_bad_engine_speed(rpm, capsys):
    assert main(["analyze", "--engine-rpm", rpm]) == 2
    assert "--engine-rpm" in capsys.readouterr().err
