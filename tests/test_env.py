"""The environments: interface, rewards, termination/truncation, saturation, determinism."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from quadpilot.sim import constants as C
from quadpilot.sim import contract as K
from quadpilot.sim.contract import OBS_DIM
from quadpilot.sim.observation import action_to_pwm, build_observation, saturate_error
from quadpilot.sim.rewards import DistanceHistory, reward
from quadpilot.sim.trajectories import HOME, make_trajectory
from quadpilot.sim.vec_env import EPISODE_STEPS, TaskConfig, VecQuadEnv

HOVER_ACTION = np.full((1, 4), C.hover_pwm() / 100, dtype=np.float32)


@pytest.mark.parametrize("env_id,kwargs", [
    ("quadpilot/Hover-v0", {}),
    ("quadpilot/Hover-v0", {"reward": "rpid"}),
    *[("quadpilot/Track-v0", {"trajectory": t, "speed": 1.5})
      for t in ("fixed", "step", "line", "square", "sine", "recovery90")],
])
def test_env_checker_passes(env_id, kwargs):
    env = gym.make(env_id, **kwargs)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space.shape == (OBS_DIM,) and env.action_space.shape == (4,)
    env.close()


def _hover_flight(layout: str, steps: int = 4) -> list[np.ndarray]:
    """Observations of a short hover-thrust flight from the step scenario's start."""
    env = VecQuadEnv(1, TaskConfig(trajectory="step", random_start=False, observation=layout))
    obs = [env.reset()]
    for _ in range(steps):
        obs.append(env.step(HOVER_ACTION)[0])
    env.close()
    return obs


FIELDS = {f.name: f for f in K.LAYOUTS["integral"]}
ORIGINAL = {layout: tuple(f.name for f in fields) for layout, fields in K.LAYOUTS.items()}
"""The contract's field order as shipped (read before any test changes it)."""


def _spans(names) -> dict[str, slice]:
    """Field name -> slice for fields in this order (computed here, not by the contract)."""
    sizes = [FIELDS[n].size for n in names]
    starts = np.cumsum([0, *sizes])
    return {n: slice(int(a), int(a) + size) for n, a, size in zip(names, starts, sizes)}


def _set_order(monkeypatch, layout: str, names) -> None:
    monkeypatch.setitem(K.LAYOUTS, layout, tuple(FIELDS[n] for n in names))


def test_an_env_built_from_a_modified_contract_produces_the_modified_layout(monkeypatch):
    """Reorder the contract's fields (the integral first): the env's observations follow, each
    field holding the same values it held where the shipped table put it."""
    reordered = {"base": ("ang_vel", "rotation", "lin_vel", "pos_error"),
                 "integral": ("pos_error_integral", "lin_vel", "pos_error", "ang_vel", "rotation")}
    for layout, names in reordered.items():
        shipped = _hover_flight(layout)
        _set_order(monkeypatch, layout, names)
        modified = _hover_flight(layout)
        old, new = _spans(ORIGINAL[layout]), _spans(names)
        assert not np.array_equal(modified[-1], shipped[-1])
        for was, now in zip(shipped, modified):
            for name in names:
                np.testing.assert_array_equal(now[:, new[name]], was[:, old[name]], err_msg=name)


def test_the_baseline_reads_the_contract(monkeypatch):
    """The classical controller finds each field where the contract puts it."""
    from quadpilot.sim.baseline import CascadedPID
    obs = _hover_flight("base")[-1][0]
    pwm = CascadedPID()(obs)
    names = ("lin_vel", "ang_vel", "pos_error", "rotation")
    _set_order(monkeypatch, "base", names)
    old, new = _spans(ORIGINAL["base"]), _spans(names)
    moved = np.empty_like(obs)
    for name in names:
        moved[new[name]] = obs[old[name]]
    np.testing.assert_array_equal(CascadedPID()(moved), pwm)


def test_saturation_scales_long_errors_onto_the_sphere():
    err = np.array([[10.0, 0, 0], [1.0, 2.0, 2.0], [0.1, -0.2, 0.3], [3.0, -3.0, 0]], np.float32)
    out = saturate_error(err)
    np.testing.assert_allclose(
        np.linalg.norm(out, axis=1), [3.2, 3.0, np.linalg.norm(err[2]), 3.2], rtol=1e-6
    )
    np.testing.assert_array_equal(out[1:3], err[1:3])  # inside: unchanged bits
    np.testing.assert_allclose(
        out[3] / np.linalg.norm(out[3]), err[3] / np.linalg.norm(err[3]), rtol=1e-6
    )
    obs = build_observation(np.zeros((1, 3)), np.array([[0.0, -5.0, 0]]), np.eye(3).reshape(1, 9),
                            np.zeros((1, 3)), np.zeros((1, 3)))
    np.testing.assert_allclose(obs[0, :3], [0, 3.2, 0], rtol=1e-6)


def test_action_maps_to_pwm_percent_clipped():
    np.testing.assert_array_equal(action_to_pwm([[-0.5, 0.0, 0.5, 2.0]]), [[0, 0, 50, 100]])


def test_rewards_equal_hand_computed_values():
    e = [0.5, 0.4, 0.3]
    hist = DistanceHistory(1)
    hist.reset(0, 0.6)  # e_0, the distance at reset
    got = {"rp": [], "rpi": [], "rpid": []}
    for et in e:
        hist.push(np.array([et]))
        for name in got:
            got[name].append(float(reward(name, np.array([et]), hist)[0]))
    assert got["rp"] == pytest.approx([4 - 1.2 * 0.5, 4 - 1.2 * 0.4, 4 - 1.2 * 0.3])
    assert got["rpi"] == pytest.approx([
        4 - 0.625 * 0.5 - 0.0625 * (0.6 + 0.5),
        4 - 0.625 * 0.4 - 0.0625 * (0.6 + 0.5 + 0.4),
        4 - 0.625 * 0.3 - 0.0625 * (0.6 + 0.5 + 0.4 + 0.3)])
    assert got["rpid"] == pytest.approx([
        4 - 0.416 * 0.5 - 0.0416 * 1.1 - 0.416 * (0.5 - 0.6),
        4 - 0.416 * 0.4 - 0.0416 * 1.5 - 0.416 * (0.4 - 0.5),
        4 - 0.416 * 0.3 - 0.0416 * 1.8 - 0.416 * (0.3 - 0.4)])


def test_precision_reward_is_steepest_at_the_target_and_like_rp_beyond_5_cm():
    e = np.array([0.0, 0.005, 0.03, 0.05, 1.0, 2.9])
    hist = DistanceHistory(len(e))
    hist.push(e)
    rp, rpl = reward("rp", e, hist), reward("rpl", e, hist)
    np.testing.assert_allclose(rp - rpl, 0.25 * np.log(1 + np.minimum(e, 0.05) / 0.01), rtol=1e-12)
    assert rpl[0] == 4.0 and np.all(np.diff(rpl) < 0) and rpl[-1] > 0  # still worth flying at 2.9 m
    assert (rp - rpl)[1] - (rp - rpl)[0] > 10 * (1.2 * 0.005)  # the last 5 mm: 10x what rp pays
    np.testing.assert_allclose((rp - rpl)[3:], (rp - rpl)[3], rtol=1e-12)  # beyond 5 cm: rp's slope


def test_lead_reward_is_rpl_with_rps_term_on_where_the_vehicle_heads():
    e, e_lead = np.array([0.0, 0.02, 1.0]), np.array([0.4, 0.02, 0.6])
    hist = DistanceHistory(len(e))
    hist.push(e)
    rpl, lead = reward("rpl", e, hist), reward("rpl_lead", e, hist, e_lead)
    np.testing.assert_allclose(rpl - lead, 1.2 * (e_lead - e), rtol=1e-12)
    assert lead[0] < lead[1]   # at the target at 1 m/s costs more than 2 cm off at rest
    with pytest.raises(ValueError, match="e_lead"):
        reward("rpl_lead", e, hist)


def test_env_leads_the_distance_by_the_velocity_it_reads():
    from quadpilot.sim.bullet import bullet
    from quadpilot.sim.rewards import LEAD_S
    env = VecQuadEnv(2, TaskConfig(reward="rpl_lead", random_start=False), seed=0)
    try:
        env.reset()
        bullet().resetBaseVelocity(env.world.bodies[1], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0],
                                   physicsClientId=env.world.cid)
        _, rew, *_ = env.step_pwm(np.full((2, 4), C.hover_pwm()))
        w, hist = env.world, DistanceHistory(2)
        e = np.linalg.norm(env.target - w.position, axis=1)
        e_lead = np.linalg.norm(env.target - (w.position + LEAD_S * w.lin_vel), axis=1)
        hist.push(e)
        np.testing.assert_allclose(rew, reward("rpl_lead", e, hist, e_lead), rtol=1e-12)
        assert e_lead[1] > e[1] + 0.3 and rew[1] < rew[0]   # the moving one is led off
    finally:
        env.close()


def test_reward_history_keeps_only_the_last_ten():
    hist = DistanceHistory(1)
    hist.reset(0, 100.0)
    for k in range(12):
        hist.push(np.array([float(k)]))
    assert hist.values.sum() == sum(range(2, 12))


def test_truncation_fires_at_step_250_not_before():
    env = VecQuadEnv(1, TaskConfig(random_start=False), autoreset=False)
    env.reset()
    for k in range(1, EPISODE_STEPS + 1):
        _, rew, term, trunc, _ = env.step(HOVER_ACTION)
        assert not term[0]
        assert bool(trunc[0]) == (k == EPISODE_STEPS)
        assert rew[0] == pytest.approx(4.0, abs=0.05)
    env.close()


def _fly_until_terminated(action: np.ndarray, check_step=None) -> tuple[VecQuadEnv, int]:
    """Hold `action` from the fixed start until termination (at most 99 steps)."""
    env = VecQuadEnv(1, TaskConfig(random_start=False), autoreset=False)
    env.reset()
    for k in range(1, 100):
        _, _, term, trunc, _ = env.step(action)
        assert not trunc[0]
        if check_step:
            check_step(env, bool(term[0]))
        if term[0]:
            return env, k
    env.close()
    raise AssertionError("never terminated")


def test_termination_beyond_the_sphere_at_the_right_step():
    def beyond_iff_terminated(env, term):
        assert term == (np.linalg.norm(env.world.position[0] - HOME) > 3.2)
    env, k = _fly_until_terminated(np.ones((1, 4), np.float32), beyond_iff_terminated)
    assert 5 < k < 40
    env.close()


def test_termination_on_hitting_the_ground():
    env, _ = _fly_until_terminated(np.zeros((1, 4), np.float32))
    assert env.world.position[0, 2] < 0.2 and np.linalg.norm(env.world.position[0] - HOME) < 3.2
    env.close()


def test_autoreset_keeps_final_observation_and_restarts():
    env = VecQuadEnv(4, TaskConfig(max_steps=5), seed=1)
    env.reset()
    for _ in range(5):
        obs, _, _, trunc, info = env.step(np.repeat(HOVER_ACTION, 4, axis=0))
    assert trunc.all() and set(info["done_index"]) == {0, 1, 2, 3}
    assert (info["episode_length"] == 5).all() and not np.array_equal(info["final_obs"], obs)
    assert (env.steps == 0).all()
    env.close()


def _rollout(n, seed):
    env = VecQuadEnv(n, TaskConfig(), seed=seed)
    rng = np.random.default_rng(seed)
    out = [env.reset()]
    for _ in range(300):
        out.append(env.step(rng.random((n, 4), dtype=np.float32))[0])
    env.close()
    return np.stack(out)


def test_vectorised_env_is_deterministic_bit_for_bit():
    a, b = _rollout(8, 5), _rollout(8, 5)
    assert a.tobytes() == b.tobytes()
    assert a.tobytes() != _rollout(8, 6).tobytes()


def test_single_env_is_deterministic_bit_for_bit():
    def run(seed):
        env = gym.make("quadpilot/Hover-v0")
        obs = [env.reset(seed=seed)[0]]
        env.action_space.seed(seed)
        for _ in range(300):
            o, _, term, trunc, _ = env.step(env.action_space.sample())
            obs.append(o)
            if term or trunc:
                obs.append(env.reset()[0])
        env.close()
        return np.stack(obs)
    assert run(3).tobytes() == run(3).tobytes()
    assert run(3).tobytes() != run(4).tobytes()


def test_thesis_start_distribution():
    env = VecQuadEnv(256, TaskConfig(), seed=0)
    env.reset()
    pos = env.world.position
    assert np.abs(pos.mean(axis=0) - HOME).max() < 0.06
    assert np.allclose(pos.std(axis=0), 0.3, atol=0.04)
    assert np.abs(env.world.lin_vel).max() == 0.0
    env.close()


def test_trajectories():
    assert np.allclose(make_trajectory("line", 1.5).position(2.0), HOME + [3.0, 0, 0])
    sq = make_trajectory("square", 0.2)
    assert np.allclose(sq.position(5.0), HOME + [1.0, 0, 0])
    assert np.allclose(sq.position(7.5), HOME + [1.0, 0.5, 0])
    assert np.allclose(sq.position(20.0), HOME)
    sine = make_trajectory("sine", 1.0)
    assert np.allclose(sine.position(1.0), HOME + [1.0, 0, 0.5])


@pytest.mark.parametrize("kwargs,param", [
    ({"reward": "rq"}, "reward"), ({"trajectory": "circle"}, "trajectory"),
    ({"speed": -1.0}, "speed"), ({"control_hz": 7}, "control_hz"), ({"max_steps": 0}, "max_steps"),
    ({"moving_target_fraction": 1.5}, "moving_target_fraction")
])
def test_bad_configuration_raises_naming_the_parameter(kwargs, param):
    with pytest.raises(ValueError, match=param):
        TaskConfig(**kwargs).validate()
    with pytest.raises(ValueError, match=param):
        gym.make("quadpilot/Track-v0", **kwargs)


@pytest.mark.slow  # wall-clock bound: timings belong outside the default suite
def test_reset_is_cheap():
    import time
    env = VecQuadEnv(1, TaskConfig())
    env.reset(seed=0)
    t = time.perf_counter()
    for _ in range(200):
        env.reset()
    assert (time.perf_counter() - t) / 200 < 1e-3
    env.close()


def test_integral_layout_accumulates_the_error_once_per_observation():
    from quadpilot.sim.observation import integrate_error
    # Thesis starts (sd 0.3 m): some error components start inside the 0.3 m band, some outside.
    env = VecQuadEnv(8, TaskConfig(observation="integral"), seed=4, autoreset=False)
    obs = env.reset()
    assert obs.shape == (8, 21) and obs.dtype == np.float32
    dt, band = np.float32(0.05), np.float32(0.3)
    in_band = np.abs(obs[:, 0:3]) <= band
    assert in_band.any() and (~in_band).any()
    np.testing.assert_array_equal(obs[:, 18:], np.where(in_band, obs[:, 0:3] * dt, 0.0))
    expected = obs[:, 18:].copy()
    for _ in range(3):
        obs, *_ = env.step(np.repeat(HOVER_ACTION, 8, axis=0))
        e = obs[:, 0:3]
        expected = np.clip(expected + np.where(np.abs(e) <= band, e * dt, np.float32(0)), -0.5, 0.5)
        np.testing.assert_array_equal(obs[:, 18:], expected)
    env.close()
    big = integrate_error(np.full((1, 3), 0.49, np.float32), np.full((1, 3), 0.3, np.float32), dt)
    assert (big == np.float32(0.5)).all()
    far = integrate_error(np.full((1, 3), 0.25, np.float32), np.full((1, 3), 3.2, np.float32), dt)
    assert (far == np.float32(0.25)).all()  # far from the target the integral holds


def test_integral_is_reset_with_the_episode():
    # The 90-degree start: at the target, so the drift stays inside the integrator's band.
    env = VecQuadEnv(
        1,
        TaskConfig(
            trajectory="recovery90", random_start=False, observation="integral", max_steps=3
        ),
    )
    obs0 = env.reset()
    for _ in range(3):
        obs, _, _, trunc, info = env.step(HOVER_ACTION)
    assert trunc[0] and not np.array_equal(info["final_obs"][0, 18:], obs0[0, 18:])
    np.testing.assert_array_equal(obs[0, 18:], obs0[0, 18:])  # same start, fresh integral
    env.close()


def test_wander_targets_start_home_and_move_at_their_speed():
    from quadpilot.sim.trajectories import MAX_MOVING_SPEED_M_S, Wander
    rng = np.random.default_rng(0)
    for _ in range(50):
        w = Wander.draw(rng)
        assert np.array_equal(w.position(0.0), HOME) and 0 <= w.speed <= MAX_MOVING_SPEED_M_S
        dt = 1e-4
        step = (w.position(2.0 + dt) - w.position(2.0))[:2] / dt  # horizontal speed, any time
        assert np.linalg.norm(step) == pytest.approx(w.speed, rel=1e-3, abs=1e-6)
    straight = Wander(1.0, heading=0.5, turn_rate=0.0)
    barely = Wander(1.0, heading=0.5, turn_rate=1e-12)
    assert np.allclose(straight.position(2.0), barely.position(2.0))


def test_moving_target_fraction_moves_that_share_of_training_targets():
    env = VecQuadEnv(200, TaskConfig(moving_target_fraction=0.4), seed=3, autoreset=False)
    try:
        env.reset()
        env.step(np.full((200, 4), C.hover_pwm() / 100.0))
        moved = np.linalg.norm(env.target - HOME, axis=1) > 0
        assert 0.3 < moved.mean() < 0.5
    finally:
        env.close()
    plain = VecQuadEnv(4, TaskConfig(), seed=3)
    try:
        plain.reset()
        assert not plain._moving and all(t is plain.trajectory for t in plain.trajectories)
    finally:
        plain.close()
