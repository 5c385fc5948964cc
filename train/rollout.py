"""Rollout workers: each owns a vectorised env and a numpy copy of the actor, and returns a
batch of raw transitions per update. The learner process never steps physics when
n_workers > 0, so both cores run physics while rolling out and both run torch while learning.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import signal
import threading
import time
import traceback

import numpy as np

from quadpilot.sim.vec_env import TaskConfig, VecQuadEnv
from quadpilot.train.policy import ACTION_EPS, thrust_mean_shift


class NumpyActor:
    """The actor's forward pass in numpy (float32): normalise, hidden layers, Beta heads."""

    def __init__(self, weights: dict, activation: str):
        self.w = weights
        self.act = np.tanh if activation == "tanh" else (lambda x: np.maximum(x, 0))
        self.n_hidden = sum(1 for k in weights if k.startswith("body.") and k.endswith(".weight"))

    def concentrations(self, obs_norm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h = obs_norm
        for i in range(self.n_hidden):
            h = self.act(h @ self.w[f"body.{2 * i}.weight"].T + self.w[f"body.{2 * i}.bias"])
        a = h @ self.w["alpha_head.weight"].T + self.w["alpha_head.bias"]
        b = h @ self.w["beta_head.weight"].T + self.w["beta_head.bias"]
        return np.logaddexp(0, a) + 1.0, np.logaddexp(0, b) + 1.0

    def sample(self, obs_norm: np.ndarray, rng: np.random.Generator,
               thrust_curve: tuple[float, float] | None) -> np.ndarray:
        """One exploring action per row (float32, what the env applies), shifted on the thrust
        curve when one is given."""
        alpha, beta = self.concentrations(obs_norm)
        action = np.clip(rng.beta(alpha, beta), ACTION_EPS, 1 - ACTION_EPS)
        if thrust_curve is not None:
            action = action - thrust_mean_shift(alpha, beta, thrust_curve)
        return action.astype(np.float32)


def rollout(env: VecQuadEnv, obs: np.ndarray, actor: NumpyActor, mean, std, clip: float,
            n_steps: int, rng: np.random.Generator, thrust_curve):
    """n_steps of every vehicle; returns (batch dict, next obs)."""
    n = env.n
    b = {"obs": np.empty((n_steps, n, obs.shape[1]), np.float32),
         "actions": np.empty((n_steps, n, 4), np.float32),
         "rewards": np.empty((n_steps, n), np.float64),
         "terminated": np.empty((n_steps, n), bool),
         "truncated": np.empty((n_steps, n), bool),
         "final_obs": np.zeros((n_steps, n, obs.shape[1]), np.float32),
         "ep_returns": [], "ep_lengths": []}
    for t in range(n_steps):
        b["obs"][t] = obs
        action = actor.sample(np.clip((obs - mean) / std, -clip, clip), rng, thrust_curve)
        obs, rew, term, trunc, info = env.step(action)
        b["actions"][t], b["rewards"][t] = action, rew
        b["terminated"][t], b["truncated"][t] = term, trunc
        if "done_index" in info:
            idx = info["done_index"]
            b["final_obs"][t, idx] = info["final_obs"][idx]
            b["ep_returns"] += info["episode_return"].tolist()
            b["ep_lengths"] += info["episode_length"].tolist()
    return b, obs


class LocalRoller:
    """Rolls out in this process (n_workers == 0)."""

    def __init__(self, task: TaskConfig, n_envs: int, seed: int):
        self.env = VecQuadEnv(n_envs, task, seed=seed)
        self.rng = np.random.default_rng([seed, 1])
        self.obs = self.env.reset()

    def collect(self, weights, activation, mean, std, clip, n_steps, thrust_curve):
        b, self.obs = rollout(self.env, self.obs, NumpyActor(weights, activation), mean, std, clip,
                              n_steps, self.rng, thrust_curve)
        return [(b, self.obs)]

    def close(self):
        self.env.close()


def _worker(conn, task: TaskConfig, n_envs: int, seed: int) -> None:
    try:
        roller = LocalRoller(task, n_envs, seed)
        conn.send(("ready", None))
        while True:
            msg, payload = conn.recv()
            if msg == "close":
                break
            conn.send(("ok", roller.collect(*payload)[0]))
    except Exception:  # report instead of hanging the learner
        conn.send(("error", traceback.format_exc()))
    finally:
        conn.close()


@contextlib.contextmanager
def sigint_ignored():
    """Processes started inside ignore SIGINT from birth (an ignored signal stays ignored
    across exec, and Python then installs no KeyboardInterrupt handler). Ctrl-C reaches the
    whole process group; only the learner should answer it, with one line, not each worker
    with a traceback. The learner then closes the workers."""
    if threading.current_thread() is not threading.main_thread():
        yield  # signal handlers can only be changed from the main thread
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class WorkerPool:
    """n worker processes, each with `n_envs` vehicles; worker k is seeded from (seed, k)."""

    CLOSE_TIMEOUT_S = 5.0

    def __init__(self, task: TaskConfig, n_workers: int, n_envs: int, seed: int):
        ctx = mp.get_context("spawn")
        self.conns, self.procs = [], []
        with sigint_ignored():
            for k in range(n_workers):
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_worker, args=(child, task, n_envs, seed * 1000 + k),
                                   daemon=True)
                proc.start()
                self.conns.append(parent)
                self.procs.append(proc)
        for c in self.conns:
            self._receive(c)

    @staticmethod
    def _receive(conn):
        msg, payload = conn.recv()
        if msg == "error":
            raise RuntimeError(f"rollout worker failed:\n{payload}")
        return payload

    def collect(self, weights, activation, mean, std, clip, n_steps, thrust_curve):
        for c in self.conns:
            c.send(("collect", (weights, activation, mean, std, clip, n_steps, thrust_curve)))
        return [self._receive(c) for c in self.conns]

    def close(self):
        for c in self.conns:
            try:
                c.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for c, p in zip(self.conns, self.procs):
            deadline = time.monotonic() + self.CLOSE_TIMEOUT_S
            while p.is_alive() and time.monotonic() < deadline:
                # After an interrupt a worker may still be sending the batch nobody asked for
                # any more: read it, so that it gets to the close message.
                try:
                    if c.poll(0.05):
                        c.recv()
                except (EOFError, OSError):
                    pass
                p.join(timeout=0.05)
            if p.is_alive():
                p.kill()
            c.close()
