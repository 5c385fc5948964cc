"""The demo's printed comparison (the full demo builds firmware: see `make demo`)."""

from quadpilot.demo import comparison_lines


def test_comparison_lines_show_both_controllers_and_what_decides_each_scenario():
    hover = {"steps": 250, "rms_error_m": 0.02, "ss_abs_error_m": [0.0022, 0.0057, 0.0007],
             "pwm_std": [0.7, 0.88, 0.7, 0.86]}
    result = {"compare": ["policy", "baseline"], "scenarios": {
        "hover_0.2": {"policy": hover, "baseline": {**hover, "pwm_std": [0.0] * 4}},
        "random": {"policy": {"success_rate": 1.0}, "baseline": {"success_rate": 0.99}}}}
    lines = "\n".join(comparison_lines(result)).splitlines()
    assert len(lines) == 4
    assert "policy" in lines[0] and "2.2/5.7/0.7 mm" in lines[0] and "pwm std <= 0.88 %" in lines[0]
    assert "baseline" in lines[1] and "pwm std <= 0.00 %" in lines[1]
    assert "success 1.00" in lines[2] and "baseline: success 0.99" in lines[3]
