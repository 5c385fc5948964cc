"""Airframes as data: the files' schema check, the default airframe's flights unchanged bit for
bit, the physics an airframe adds (angular damping), the contract hash per airframe."""

import hashlib
import json
import math
import os
import platform
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from quadpilot.cli import main
from quadpilot.sim import constants as C
from quadpilot.sim.airframe import (SHIPPED, AirframeError, airframe_file, default_airframe,
                                    load_airframe, parse_airframe)
from quadpilot.sim.baseline import CascadedPID
from quadpilot.sim.contract import ContractMismatch, check_contract, contract_hash
from quadpilot.sim.flight import PerVehicle, fly, fly_batch
from quadpilot.sim.metrics import flight_metrics
from quadpilot.sim.scenarios import eval_task
from quadpilot.sim.vec_env import TaskConfig
from quadpilot.sim.vehicle import (DISTURBANCES, DomainRandomization, QuadrotorWorld,
                                   VehicleParams, covering)

ARDRONE2_TEXT = airframe_file("ardrone2").read_text()


def fingerprint(traces) -> str:
    m = hashlib.sha256()
    for t in traces:
        for a in (t.position, t.pwm, t.obs):
            m.update(np.ascontiguousarray(a).tobytes())
    return m.hexdigest()[:16]


# Recorded with the simulator's linear algebra in a fixed order (sim/fixed_order.py). Before
# it, numpy's BLAS calls made a flight depend on the CPU: the code before airframes were data
# (main at 02c5c7d) and this code gave the same fingerprints as each other on each machine
# checked, but another set on each machine.
TODAYS_FLIGHTS = {
    ("baseline", "step", 0.2, 1): "d3e5a7bbeec70d44",
    ("baseline", "weak_motor", 0.2, 1): "1fd4e294bd87ad13",
    ("baseline", "wind", 0.2, 4): "d04d5e745f9115bf",
    ("baseline", "random_perturbed", 0.2, 8): "25ad2d3bd43cb35f",
    ("baseline", "square", 1.5, 1): "241ae6274fff25ff",
}


def baseline_flight(scenario: str, speed: float, n: int, airframe: str = "ardrone2") -> str:
    af = load_airframe(airframe)
    baseline = PerVehicle(lambda k: CascadedPID(airframe=af))
    task = eval_task(scenario, speed)
    task = replace(task, vehicle=replace(task.vehicle, airframe=af))
    return fingerprint(fly_batch(baseline, task, list(range(n))))


@pytest.mark.parametrize("key", sorted(TODAYS_FLIGHTS))
def test_the_default_airframe_flies_todays_flights_bit_for_bit(key):
    _, scenario, speed, n = key
    assert baseline_flight(scenario, speed, n) == TODAYS_FLIGHTS[key]


def wire_fields(n: int = 500) -> str:
    """The SITL harness's ODOMETRY fields for random states, and their decoding: the frame
    changes' products and norms (firmware_sim/frames.py)."""
    from quadpilot.firmware_sim import frames
    rng = np.random.default_rng(7)
    m = hashlib.sha256()
    for _ in range(n):
        q = rng.normal(size=4)
        o = frames.sim_state_to_odometry(rng.normal(size=3), q / math.sqrt(float((q * q).sum())),
                                         rng.normal(size=3), rng.normal(size=3))
        for a in (o.pos_ned, o.q_wxyz, o.vel_frd, o.rates_frd, *frames.odometry_to_sim_state(o)):
            m.update(np.asarray(a).tobytes())
    return m.hexdigest()[:16]


def cpu_sensitive_results() -> list[str]:
    """Flights through every linear-algebra call of the simulator and the baseline (the
    ardrone2 wrench, PX4 SIH's folded drag and damping), and the SITL wire values."""
    return [baseline_flight("step", 0.2, 1), baseline_flight("wind", 0.2, 2, "px4_sihsim_quadx"),
            wire_fields()]


@pytest.mark.skipif(platform.machine() != "x86_64", reason="OpenBLAS core names are x86's")
def test_a_flight_does_not_depend_on_the_cpus_blas_kernel_or_simd():
    """The same flights and wire values in a process whose OpenBLAS runs its plainest kernel
    (Prescott: no AVX, no FMA) and whose numpy dispatches no SIMD beyond its baseline: the same
    bits."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__
    except ImportError:  # numpy 1.x
        from numpy.core._multiarray_umath import __cpu_features__
    env = dict(os.environ, OPENBLAS_CORETYPE="Prescott",
               NPY_DISABLE_CPU_FEATURES=" ".join(
                   f for f in ("X86_V3", "X86_V4", "AVX512_ICL", "AVX512_SPR")
                   if __cpu_features__.get(f)))
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); import test_airframe; "
            "print(json.dumps(test_airframe.cpu_sensitive_results()))")
    out = subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent)], env=env,
                         capture_output=True, text=True, check=True).stdout
    assert json.loads(out.splitlines()[-1]) == cpu_sensitive_results()


def test_the_shipped_policy_flies_its_training_task_bit_for_bit(tmp_path):
    # Domain randomisation (mass, gain, motor lag, noise, wind), wide starts, moving targets;
    # flown by the numpy reference of its ONNX export (torch's kernels, like BLAS, round by CPU).
    from quadpilot.base.resources import shipped_policy
    from quadpilot.export.onnx_export import export_onnx
    from quadpilot.export.reference import ReferencePolicy
    policy = ReferencePolicy(export_onnx(shipped_policy(), tmp_path / "policy.onnx")[0])
    task = TaskConfig(random_start=True, observation="integral",
                      domain_rand=covering(DomainRandomization(), DISTURBANCES),
                      wide_start_fraction=0.3, moving_target_fraction=0.4)
    assert fingerprint(fly_batch(policy, task, list(range(6)))) == "e4dada5e2e11b625"


def test_shipped_airframes_load_and_the_default_is_the_constants():
    for name in SHIPPED:
        af = load_airframe(name)
        assert af.name == name and len(af.digest()) == 16
        assert {k for k, _ in af.sources} >= {"mass_kg", "thrust_coeffs", "rotor_spin"}
    af = default_airframe()
    assert (af.mass_kg, af.inertia_kg_m2) == (C.MASS_KG, C.INERTIA_KG_M2)
    assert af.thrust_coeffs == C.THRUST_COEFFS
    assert af.hover_pwm(af.mass_kg, C.GRAVITY) == C.hover_pwm()
    assert len({load_airframe(n).digest() for n in SHIPPED}) == len(SHIPPED)


def test_px4_sih_motor_model_matches_its_source():
    # SIH: thrust T_MAX * u per motor, yaw torque Q_MAX * u; our motor k is PX4's index[k].
    af = load_airframe("px4_sihsim_quadx")
    assert af.thrust_newtons(100.0) == 5.0 and af.thrust_newtons(0.0) == 0.0
    assert af.yaw_torque_per_thrust_m * 5.0 == pytest.approx(0.1)
    u = np.array([0.1, 0.2, 0.3, 0.4])  # PX4 motors 1..4: front-right, rear-left, front-left,
    # rear-right
    ours = u[list(af.px4_motor_index)] * 100.0
    torque = af.thrust_newtons(ours) @ af.torque_per_thrust()  # FLU
    sih_frd = np.array([0.2 * 5.0 * (-u[0] + u[1] + u[2] - u[3]),
                        0.2 * 5.0 * (u[0] - u[1] + u[2] - u[3]),
                        0.1 * (u[0] + u[1] - u[2] - u[3])])
    np.testing.assert_allclose(torque, sih_frd * [1, -1, -1], atol=1e-12)  # FRD -> FLU


def bad(text_from, text_to):
    assert text_from in ARDRONE2_TEXT
    return ARDRONE2_TEXT.replace(text_from, text_to)


@pytest.mark.parametrize("text,key", [
    (bad("[mass_kg]\nvalue = 0.42", "[mass_kg]\nvalue = -0.42"), "mass_kg"),
    (bad("[mass_kg]\nvalue = 0.42", "[mass_kg]\nvalue = nan"), "mass_kg"),
    (bad("value = [1, -1, 1, -1]", "value = [1, -1, 1, 2]"), "rotor_spin"),
    (bad("value = [0.26, 0.26, 0.06]", "value = [0.26, 0.26]"), "hull_half_extents_m"),
    (bad("value = [1.5618e-4, 1.0395e-2, 0.13894]", "value = [-1.0, 1.0395e-2, 0.13894]"),
     "thrust_coeffs"),
    (bad('source = "thesis sec. 4.2: PWM duty 0-100 %"', 'source = ""'), "pwm_range_percent"),
    (bad("[linear_drag_n_per_m_s]", "[linear_drag]"), "linear_drag"),
    (bad('schema = "quadpilot-airframe/1"', 'schema = "other/2"'), "schema"),
    (bad('name = "ardrone2"', 'name = "a b"'), "name"),
])
def test_a_bad_airframe_file_is_refused_naming_file_and_key(text, key):
    with pytest.raises(AirframeError) as err:
        parse_airframe(text, "'x.toml'")
    assert str(err.value).startswith(f"airframe 'x.toml': {key}: ") and "\n" not in str(err.value)


def test_missing_key_and_huge_file_are_refused(tmp_path):
    start = ARDRONE2_TEXT.index("[motor_time_constant_s]")
    end = ARDRONE2_TEXT.index("[linear_drag_n_per_m_s]")
    with pytest.raises(AirframeError, match="motor_time_constant_s: is missing"):
        parse_airframe(ARDRONE2_TEXT[:start] + ARDRONE2_TEXT[end:], "'x.toml'")
    big = tmp_path / "big.toml"
    big.write_text(ARDRONE2_TEXT + "#" * 70_000)
    with pytest.raises(AirframeError, match="bytes, more than"):
        load_airframe(str(big))
    with pytest.raises(AirframeError, match="neither a shipped airframe"):
        load_airframe("no_such_airframe")


def test_cli_refuses_a_bad_airframe_file_with_one_line(tmp_path, capsys):
    path = tmp_path / "mine.toml"
    path.write_text(bad("[mass_kg]\nvalue = 0.42", "[mass_kg]\nvalue = \"heavy\""))
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as code:
        main(["train", "--airframe", str(path), "--out", str(out)])
    assert code.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err and "mass_kg" in err
    assert not out.exists()


def test_a_users_file_flies_like_the_shipped_one(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(ARDRONE2_TEXT.replace('name = "ardrone2"', 'name = "mine"'))
    mine = load_airframe(str(path))
    assert mine.digest() == default_airframe().digest()
    task = replace(eval_task("step"), vehicle=VehicleParams(airframe=mine))
    a, b = fly(CascadedPID(airframe=mine), task), fly(CascadedPID(), eval_task("step"))
    np.testing.assert_array_equal(a.position, b.position)
    # same numbers, another name: another contract
    assert contract_hash("integral", airframe=mine) != contract_hash("integral")


def test_angular_damping_is_minus_k_omega():
    # Equal principal moments: no gyroscopic coupling, so omega keeps its direction and decays
    # as exp(-k/I t) whatever the attitude (a torque in the wrong frame would turn it).
    af = replace(load_airframe("px4_sihsim_quadx"), inertia_kg_m2=(0.025, 0.025, 0.025))
    world = QuadrotorWorld(1, params=VehicleParams(airframe=af))
    try:
        w0 = np.array([1.0, 2.0, 3.0])
        world.reset_vehicle(0, (0, 0, 50), (math.sin(0.3), 0, 0, math.cos(0.3)), ang_vel=w0,
                            motor_pwm=0.0)
        for _ in range(4):
            world.step(np.zeros((1, 4)))
        w = world.ang_vel[0]
        np.testing.assert_allclose(w / np.linalg.norm(w), w0 / np.linalg.norm(w0), atol=1e-6)
        decay = np.linalg.norm(w) / np.linalg.norm(w0)
        assert decay == pytest.approx(math.exp(-0.025 / 0.025 * 0.2), rel=2e-3)
    finally:
        world.close()


def test_the_contract_carries_the_airframe_and_refuses_another():
    px4 = load_airframe("px4_sihsim_quadx")
    # ardrone2's contract is the one every artefact before airframes carries
    assert contract_hash("integral", airframe=default_airframe()) == contract_hash("integral")
    found = contract_hash("integral", airframe=px4)
    assert found != contract_hash("integral")
    assert check_contract(found, "checkpoint 'p'", airframe=px4) == "integral"
    with pytest.raises(ContractMismatch) as err:
        check_contract(found, "checkpoint 'p'")
    assert "made for airframe 'px4_sihsim_quadx'; this run flies 'ardrone2'" in str(err.value)
    with pytest.raises(ContractMismatch, match="made for airframe 'ardrone2'"):
        check_contract(contract_hash("base"), "checkpoint 'p'", airframe=px4)


@pytest.mark.parametrize("name", ["px4_sihsim_quadx", "crazyflie21"])
def test_the_derived_baseline_flies_every_shipped_airframe(name):
    af = load_airframe(name)
    vehicle = VehicleParams(airframe=af)
    for scenario in ("hover", "step", "recovery90"):
        task = replace(eval_task(scenario), vehicle=vehicle)
        m = flight_metrics(fly(CascadedPID(airframe=af), task))
        assert m["steps"] == 250 and not m["terminated"] and max(m["ss_abs_error_m"]) < 0.02




def test_eval_refuses_a_policy_of_another_airframe_with_one_line(tmp_path, capsys):
    from quadpilot.base.resources import shipped_policy
    px4 = str(shipped_policy("hover_px4_sih"))
    out = tmp_path / "e.json"
    assert main(["eval", px4, "--scenario", "hover", "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "made for airframe 'px4_sihsim_quadx'" in err
    assert main(["eval", str(shipped_policy()), "--airframe", "px4_sihsim_quadx", "--scenario",
                 "hover", "--json", str(out)]) == 2
    assert "made for airframe 'ardrone2'" in capsys.readouterr().err
    assert not out.exists()


SHIPPED_POLICIES = {"hover_int_dr": "ardrone2", "hover_px4_sih": "px4_sihsim_quadx",
                    "step_px4_sih": "px4_sihsim_quadx", "hover_cf21": "crazyflie21"}


def test_every_shipped_airframe_has_a_policy_that_hovers_on_it(tmp_path):
    """Each shipped policy names its airframe in its contract and holds the hover within 25 mm
    per axis on it, 250 steps (eval's own figures); one per shipped airframe."""
    from quadpilot.base.resources import shipped_policy
    from quadpilot.train.checkpoint import checkpoint_airframe, load_checkpoint
    assert set(SHIPPED_POLICIES.values()) == set(SHIPPED)
    for name, airframe in SHIPPED_POLICIES.items():
        assert checkpoint_airframe(load_checkpoint(shipped_policy(name))).name == airframe
        out = tmp_path / f"{name}.json"
        assert main(["eval", str(shipped_policy(name)), "--airframe", airframe, "--scenario",
                     "hover", "--json", str(out)]) == 0
        hover = json.loads(out.read_text())
        assert hover["steps"] == 250 and not hover["terminated"], name
        assert max(hover["ss_abs_error_m"]) < 0.025, (name, hover["ss_abs_error_m"])


def test_the_step_policy_settles_1m_steps_in_2s_with_at_most_20_percent_overshoot():
    """policies/step_px4_sih (rpl_lead) on its airframe in our sim, bench/step_1m.py's flights
    (10 cm band, as the PX4 flights' verdict): what the PX4 step figure asks of the policy
    before any estimator; the rpl recipe it replaced overshot x by 20.7-54 %."""
    import subprocess
    import sys
    from pathlib import Path

    from quadpilot.base.resources import shipped_policy
    bench = Path(__file__).resolve().parents[1] / "bench" / "step_1m.py"
    res = subprocess.run([sys.executable, str(bench), str(shipped_policy("step_px4_sih")),
                          "--airframe", "px4_sihsim_quadx", "--band", "0.1"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    steps = json.loads(res.stdout)["policy"]
    for axis, r in steps.items():
        assert r["settling_s"] <= 2.0 and r["overshoot_pct"] <= 20.0, (axis, r)


@pytest.mark.slow  # an ONNX + C export
def test_an_airframes_c_header_and_export_carry_its_hash(tmp_path):
    from quadpilot.firmware_sim.build import airframe_make_vars, check_policy_airframe
    from quadpilot.base.resources import shipped_policy
    from quadpilot.sim.contract_header import header_text
    px4 = load_airframe("px4_sihsim_quadx")
    text = header_text(px4)
    assert f"QP_CONTRACT_HASH_INTEGRAL 0x{contract_hash('integral', airframe=px4)}ULL" in text
    assert header_text(default_airframe()) == header_text() and airframe_make_vars(None) == {}
    px4_policy = str(shipped_policy("hover_px4_sih"))
    assert main(["export", "all", px4_policy, "--out", str(tmp_path / "c")]) == 0
    h = (tmp_path / "c" / "policy.h").read_text()
    assert f"0x{contract_hash('integral', airframe=px4)}ULL" in h
    check_policy_airframe(tmp_path / "c", px4)
    with pytest.raises(ContractMismatch, match="made for airframe 'px4_sihsim_quadx'"):
        check_policy_airframe(tmp_path / "c", None)
