"""Slow SITL checks: every scenario at both thesis speeds, long fault injection under the
sanitizers, the C unit tests and libFuzzer. Run with `pytest -m slow tests/test_sitl_slow.py`."""

from __future__ import annotations

import re
import numpy as np
import pytest

from quadpilot.firmware_sim.build import make, run_make
from quadpilot.firmware_sim.proxy import FaultProxy, Faults
from quadpilot.firmware_sim.scenario import run_scenario
from quadpilot.firmware_sim.testing import built_firmware, exported_policy
from quadpilot.sim.scenarios import SCENARIOS

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("speed", [0.2, 1.5])
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_every_scenario_250_steps_bit_exact(scenario, speed):
    r = run_scenario(exported_policy(), scenario, speed, binary=built_firmware(),
                     steps=250, through_termination=True)
    assert r["steps"] == 250 and r["bit_exact_steps"] == 250 and r["mismatches"] == 0
    assert r["end_to_end"]["positions_equal"] and r["end_to_end"]["pwm_equal"]


def test_long_fault_injection_under_sanitizers_with_two_restarts():
    def restarts(k, link):
        if k in (60, 170):
            link.fw.restart()
    r = run_scenario(exported_policy(), "square", 1.5, binary=built_firmware(sanitize=True),
                     steps=250, through_termination=True, step_timeout_s=0.03, max_resends=100,
                     proxy_factory=lambda port: FaultProxy(port, Faults(0.10, 0.01, 0.05, 0.05),
                                                           seed=7),
                     before_step=restarts)
    assert r["steps"] == 250 and r["mismatches"] == 0
    assert r["end_to_end"]["positions_equal"]
    assert r["firmware_exit_codes"] == [0, 0, 0]
    assert np.isfinite(np.array(r["trace"]["position_enu"])).all()
    p = r["proxy_counters"]
    assert p["to_fw"]["corrupted"] + p["to_sim"]["corrupted"] > 0
    assert r["firmware_counters"]["malformed_datagrams"] > 0


def test_c_unit_tests_plain_and_sanitized():
    make(exported_policy(), "test")  # raises with make's output on any failure


def test_fuzz_input_path_60s_no_crash():
    out, log = run_make(exported_policy(), "fuzz", {"FUZZ_SECONDS": 60})
    runs = re.search(r"stat::number_of_executed_units:\s*(\d+)", log)
    assert runs and int(runs.group(1)) > 10_000, log[-2000:]
    assert not list((out / "fuzz").glob("crash-*")) and not list((out / "fuzz").glob("leak-*"))


def test_signed_flight_through_faults_and_restart(tmp_path):
    import os
    key = tmp_path / "key.bin"
    key.write_bytes(os.urandom(32))

    def restart(k, link):
        if k == 80:
            link.fw.restart()
    r = run_scenario(exported_policy(), "line", 1.5, binary=built_firmware(), steps=200,
                     through_termination=True, signing_key_file=key, step_timeout_s=0.03,
                     max_resends=100, before_step=restart,
                     proxy_factory=lambda port: FaultProxy(port, Faults(0.10, 0.01, 0.05, 0.05),
                                                           seed=3))
    assert r["signing"] and r["steps"] == 200 and r["mismatches"] == 0
    assert r["end_to_end"]["positions_equal"]
    assert r["firmware_counters"]["unsigned_rejected"] == 0
