"""PPO with a Beta policy, top to bottom (after CleanRL's single-file PPO).

collect rollouts (workers) -> normalise observations -> values, bootstrapping truncated episodes
from their final observation -> GAE(lambda) -> clipped-surrogate epochs over minibatches ->
metrics row -> atomic checkpoint (the record) -> metrics.csv rewritten from it.
Hyperparameters: `train.config.PPOConfig`.
"""

from __future__ import annotations

import csv
import io
import sys
import time
from collections import deque
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch
from torch import nn

from quadpilot.sim.contract import ACT_DIM, obs_dim
from quadpilot.sim.vec_env import TaskConfig
from quadpilot.sim.vehicle import VehicleParams
from quadpilot.base.artifacts import atomic_write_bytes
from quadpilot.train.checkpoint import load_checkpoint, save_checkpoint
from quadpilot.train.config import PPOConfig
from quadpilot.train.policy import BetaActor, Critic, RunningNorm, action_thrust_curve
from quadpilot.train.rollout import LocalRoller, WorkerPool
from quadpilot.train.tensorboard_log import TensorBoardLog

METRIC_COLUMNS = ("update", "env_steps", "wall_s", "mean_return_100", "mean_ep_len_100",
                  "policy_loss", "value_loss", "approx_kl", "entropy", "clipfrac", "lr", "sps")


def task_to_dict(task: TaskConfig) -> dict:
    return asdict(task)


LEGACY_VEHICLE_ZEROS = ("wind_n",)
"""Vehicle fields of older checkpoints that always held zeros there (the steady wind moved into
the domain randomisation): dropped when zero, refused otherwise."""


def saved_config(d: dict) -> PPOConfig:
    """A checkpoint's configuration, each field checked (ValueError naming the first bad one)."""
    try:
        return PPOConfig.from_dict(d).validate()
    except (TypeError, ValueError) as exc:
        raise ValueError(f"the checkpoint's config: {exc}") from None


def task_from_dict(d: dict) -> TaskConfig:
    """A checkpoint's task; ValueError with one line if its keys are not TaskConfig's."""
    try:
        return _task_from_dict(d)
    except (TypeError, KeyError, AttributeError) as exc:
        raise ValueError(f"the checkpoint's task is not a TaskConfig ({type(exc).__name__}: "
                         f"{exc})") from None


def _task_from_dict(d: dict) -> TaskConfig:
    d, vehicle = dict(d), dict(d["vehicle"])
    for name in LEGACY_VEHICLE_ZEROS:
        if any(vehicle.pop(name, ())):
            raise ValueError(f"the checkpoint's vehicle has a non-zero {name}, which this version "
                             f"no longer models there")
    d["vehicle"] = VehicleParams(**vehicle)
    return TaskConfig(**d)


def progress_bar(done: int, total: int, batch: int):
    """A tqdm bar over environment steps that ends at its total: updates come in whole batches,
    so the total is the step count the run will really reach. None when stderr is not a
    terminal (a redirected log gets no carriage returns)."""
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    final = done + -(-(total - done) // batch) * batch if total > done else done
    return tqdm(total=final, initial=done, unit="step", dynamic_ncols=True)


def write_metrics(path: Path, rows: list[dict]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=METRIC_COLUMNS)
    w.writeheader()
    w.writerows(rows)
    atomic_write_bytes(path, buf.getvalue().encode())


class Trainer:
    """Holds the learner state; `run()` trains until total_steps (or `stop_fn` says stop)."""

    def __init__(self, cfg: PPOConfig, task: TaskConfig, seed: int, out_dir: str | Path,
                 resume: bool = False, progress: bool = False, extra_meta: dict | None = None,
                 tensorboard: str | Path | None = None):
        cfg.validate()
        task = replace(task, wide_start_fraction=cfg.wide_start_fraction,
                       moving_target_fraction=cfg.moving_target_fraction)
        task.validate()
        self.cfg, self.task, self.seed = cfg, task, seed
        self.thrust_curve = action_thrust_curve(task.vehicle.airframe) if cfg.thrust_shift else None
        self.out = Path(out_dir)
        self.progress = progress
        self.tensorboard = tensorboard
        self.extra_meta = extra_meta or {}
        torch.manual_seed(seed)
        self.obs_dim = obs_dim(task.observation)
        self.actor = BetaActor(self.obs_dim, ACT_DIM, cfg.hidden, cfg.activation)
        self.critic = Critic(self.obs_dim, cfg.hidden, cfg.activation)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.learning_rate, eps=1e-5)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.learning_rate, eps=1e-5)
        self.norm = RunningNorm(self.obs_dim, cfg.obs_clip)
        self.env_steps, self.updates, self.wall_s = 0, 0, 0.0
        self.rows: list[dict] = []
        self.returns, self.lengths = deque(maxlen=100), deque(maxlen=100)
        if resume:
            self._restore(load_checkpoint(self.out / "checkpoint.pt", resumable=True))

    # -- persistence ---------------------------------------------------------------------------
    def _restore(self, ck: dict) -> None:
        # The total may differ: that is how a run is extended (`train --resume DIR --steps N`).
        saved = saved_config(ck["config"])
        same_cfg = replace(saved, total_steps=self.cfg.total_steps) == self.cfg
        if not same_cfg or task_from_dict(ck["task"]) != self.task:
            raise ValueError("--resume: the run folder was trained with another configuration")
        self.actor.load_state_dict(ck["actor"])
        self.critic.load_state_dict(ck["critic"])
        self.actor_opt.load_state_dict(ck["actor_opt"])
        self.critic_opt.load_state_dict(ck["critic_opt"])
        self.norm = RunningNorm.from_state(ck["obs_norm"])
        self.env_steps, self.updates, self.wall_s = ck["env_steps"], ck["updates"], ck["wall_s"]
        self.rows = list(ck["metrics"])
        self.returns.extend(ck["recent_returns"])
        self.lengths.extend(ck["recent_lengths"])
        torch.set_rng_state(ck["torch_rng"])

    def save(self) -> None:
        save_checkpoint(self.out / "checkpoint.pt", actor=self.actor, norm=self.norm,
                        layout=self.task.observation, extra={
            "config": self.cfg.to_dict(), "task": task_to_dict(self.task), "seed": self.seed,
            "reward": self.task.reward, "env_steps": self.env_steps, "updates": self.updates,
            "wall_s": self.wall_s, "critic": self.critic.state_dict(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "metrics": self.rows, "recent_returns": list(self.returns),
            "recent_lengths": list(self.lengths), "torch_rng": torch.get_rng_state(),
            **self.extra_meta})
        write_metrics(self.out / "metrics.csv", self.rows)

    # -- the algorithm -------------------------------------------------------------------------
    def run(self, stop_fn=None) -> None:
        cfg = self.cfg
        # Workers restart their episodes on resume, seeded from (seed, updates done).
        roll_seed = self.seed if self.updates == 0 else self.seed + 7919 * self.updates
        pool = (
            WorkerPool(self.task, cfg.n_workers, cfg.envs_per_worker, roll_seed)
            if cfg.n_workers
            else LocalRoller(self.task, cfg.envs_per_worker, roll_seed)
        )
        bar = (progress_bar(self.env_steps, cfg.total_steps, cfg.batch_size) if self.progress
               else None)
        tb = TensorBoardLog(self.tensorboard) if self.tensorboard else None
        threads = torch.get_num_threads()
        torch.set_num_threads(cfg.torch_threads)
        try:
            while self.env_steps < cfg.total_steps:
                t0 = time.perf_counter()
                stats = self._update(pool)
                self.wall_s += time.perf_counter() - t0
                self.updates += 1
                self._log(stats, time.perf_counter() - t0)
                if tb is not None:
                    tb.write(self.rows[-1])
                if bar is not None:
                    bar.update(cfg.batch_size)
                    bar.set_postfix(sps=f"{self.rows[-1]['sps']:.0f}",
                                    ret=f"{self.rows[-1]['mean_return_100']:.1f}")
                stop = bool(stop_fn and stop_fn(self))
                if (
                    stop
                    or self.updates % cfg.checkpoint_every == 0
                    or self.env_steps >= cfg.total_steps
                ):
                    self.save()
                if stop:
                    break
        finally:
            torch.set_num_threads(threads)
            pool.close()
            if bar is not None:
                bar.close()
            if tb is not None:
                tb.close()

    def _update(self, pool) -> dict:
        cfg = self.cfg
        if cfg.anneal_lr:
            lr = cfg.learning_rate * max(1.0 - self.env_steps / cfg.total_steps, 0.0)
            for opt in (self.actor_opt, self.critic_opt):
                opt.param_groups[0]["lr"] = lr
        weights = {k: v.detach().numpy().copy() for k, v in self.actor.state_dict().items()}
        mean, std = self.norm.mean.astype(np.float32), self.norm.std32()
        parts = pool.collect(
            weights, cfg.activation, mean, std, cfg.obs_clip, cfg.n_steps, self.thrust_curve
        )

        def cat(key):
            return np.concatenate([p[0][key] for p in parts], axis=1)
        obs, actions, final_obs = cat("obs"), cat("actions"), cat("final_obs")
        rewards = cat("rewards") * cfg.reward_scale
        terminated, truncated = cat("terminated"), cat("truncated")
        next_obs = np.concatenate([p[1] for p in parts], axis=0)
        for p in parts:
            self.returns.extend(p[0]["ep_returns"])
            self.lengths.extend(p[0]["ep_lengths"])
        T, N = rewards.shape
        self.env_steps += T * N

        def normalise(x):  # with the statistics the workers acted on
            return torch.from_numpy(np.clip((x - mean) / std, -cfg.obs_clip, cfg.obs_clip))

        self.norm.update(obs.reshape(-1, self.obs_dim))
        obs_n = normalise(obs.reshape(-1, self.obs_dim))
        act = torch.from_numpy(actions.reshape(-1, ACT_DIM))
        # The observation one control step later, for the smoothness term; pairs that straddle an
        # episode end (the next observation is a reset) are masked out.
        succ_n = torch.cat([obs_n[N:], normalise(next_obs)]) if cfg.smooth_coef else None
        with torch.no_grad():
            values = self.critic(obs_n).numpy().reshape(T, N)
            next_value = self.critic(normalise(next_obs)).numpy()
            # Time-limit truncation is not a real end: bootstrap from the final observation.
            if truncated.any():
                t_idx, e_idx = np.nonzero(truncated)
                rewards[t_idx, e_idx] += (
                    cfg.gamma * self.critic(normalise(final_obs[t_idx, e_idx])).numpy()
                )
            old_logp = self.actor.log_prob(obs_n, act, self.thrust_curve)[0]

        done = terminated | truncated
        succ_live = torch.from_numpy(1.0 - done.reshape(-1)).float()
        adv = np.zeros((T, N))
        last = np.zeros(N)
        for t in reversed(range(T)):
            nxt = next_value if t == T - 1 else values[t + 1]
            live = 1.0 - done[t]
            delta = rewards[t] + cfg.gamma * nxt * live - values[t]
            last = delta + cfg.gamma * cfg.gae_lambda * live * last
            adv[t] = last
        returns = torch.from_numpy((adv + values).reshape(-1)).float()
        adv_t = torch.from_numpy(adv.reshape(-1)).float()

        joint = cfg.value_steps == 0
        batch, mb = T * N, (T * N) // cfg.num_minibatches
        stats = {
            "policy_loss": [], "value_loss": [], "approx_kl": [], "entropy": [], "clipfrac": []
        }
        for _ in range(cfg.update_epochs):
            perm = torch.randperm(batch)
            for start in range(0, mb * cfg.num_minibatches, mb):
                i = perm[start:start + mb]
                logp, dist = self.actor.log_prob(obs_n[i], act[i], self.thrust_curve)
                log_ratio = logp - old_logp[i]
                ratio = log_ratio.exp()
                a = adv_t[i]
                if cfg.norm_adv:
                    a = (a - a.mean()) / (a.std() + 1e-8)
                pg_loss = torch.max(
                    -a * ratio, -a * ratio.clamp(1 - cfg.clip_coef, 1 + cfg.clip_coef)
                ).mean()
                entropy = dist.entropy().sum(-1).mean()
                loss = pg_loss - cfg.ent_coef * entropy
                if cfg.smooth_coef:  # temporal smoothness of the deterministic action (CAPS)
                    step = dist.mean - self.actor.mean_action(succ_n[i])
                    loss = loss + cfg.smooth_coef * ((step**2).sum(-1) * succ_live[i]).mean()
                if joint:
                    v_loss = 0.5 * ((self.critic(obs_n[i]) - returns[i]) ** 2).mean()
                    loss = loss + cfg.vf_coef * v_loss
                    self.critic_opt.zero_grad()
                self.actor_opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(self.actor.parameters(), cfg.max_grad_norm)
                self.actor_opt.step()
                if joint:
                    nn.utils.clip_grad_norm_(self.critic.parameters(), cfg.max_grad_norm)
                    self.critic_opt.step()
                    stats["value_loss"].append(v_loss.item())
                with torch.no_grad():
                    kl = ((ratio - 1) - log_ratio).mean().item()
                stats["policy_loss"].append(pg_loss.item())
                stats["entropy"].append(entropy.item())
                stats["approx_kl"].append(kl)
                stats["clipfrac"].append(((ratio - 1).abs() > cfg.clip_coef).float().mean().item())
            if (
                cfg.target_kl is not None
                and np.mean(stats["approx_kl"][-cfg.num_minibatches :]) > cfg.target_kl
            ):
                break
        for _ in range(cfg.value_steps):  # thesis-style separate baseline fit
            v_loss = 0.5 * ((self.critic(obs_n) - returns) ** 2).mean()
            self.critic_opt.zero_grad()
            v_loss.backward()
            nn.utils.clip_grad_norm_(self.critic.parameters(), cfg.max_grad_norm)
            self.critic_opt.step()
            stats["value_loss"].append(v_loss.item())
        out = {k: float(np.mean(v)) if v else float("nan") for k, v in stats.items()}
        out["lr"] = self.actor_opt.param_groups[0]["lr"]
        return out

    def _log(self, stats: dict, dt: float) -> None:
        self.rows.append(
            {
                "update": self.updates,
                "env_steps": self.env_steps,
                "wall_s": round(self.wall_s, 3),
                "mean_return_100": float(np.mean(self.returns)) if self.returns else float("nan"),
                "mean_ep_len_100": float(np.mean(self.lengths)) if self.lengths else float("nan"),
                **{
                    k: stats[k]
                    for k in ("policy_loss", "value_loss", "approx_kl", "entropy", "clipfrac", "lr")
                },
                "sps": self.cfg.batch_size / dt,
            }
        )
