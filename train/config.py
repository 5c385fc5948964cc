"""Every PPO hyperparameter in one dataclass, with its default and meaning, and the presets."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace


@dataclass(frozen=True)
class PPOConfig:
    # -- rollouts ---------------------------------------------------------------------------
    n_workers: int = 2            # rollout processes (0: roll out in the learner process)
    envs_per_worker: int = 32     # vehicles in each worker's PyBullet world
    n_steps: int = 64             # control steps per vehicle per update
    total_steps: int = 1_500_000  # environment steps (all vehicles) to train for
    wide_start_fraction: float = 0.0  # of training starts, uniform in a 3 m ball (0: thesis only)
    # -- returns and advantages ---------------------------------------------------------------
    gamma: float = 0.99           # discount
    gae_lambda: float = 0.95      # GAE(lambda); 1.0 = plain Monte-Carlo advantage ("no GAE")
    reward_scale: float = 0.05    # rewards are multiplied by this before learning (returns ~ 20)
    # -- optimisation ---------------------------------------------------------------------------
    learning_rate: float = 1e-3   # Adam step size for actor and critic
    anneal_lr: bool = True        # decay the step size linearly to 0 over total_steps
    update_epochs: int = 4        # passes over each batch
    num_minibatches: int = 4      # minibatches per pass
    clip_coef: float = 0.2        # likelihood-ratio clipping
    ent_coef: float = -0.005      # entropy bonus; negative = a penalty that narrows the Beta (see below)
    vf_coef: float = 0.5          # value-loss weight in the joint loss
    value_steps: int = 0          # >0: fit the critic separately, this many full-batch steps/update
    max_grad_norm: float = 0.5    # global gradient-norm clip
    norm_adv: bool = True         # normalise advantages per minibatch
    target_kl: float | None = None  # stop the epochs early past this approx. KL (None: never)
    # -- networks -------------------------------------------------------------------------------
    hidden: tuple[int, ...] = (64, 64)  # hidden widths of actor and critic (thesis: 64-64)
    activation: str = "tanh"      # hidden activation (thesis: tanh)
    obs_clip: float = 10.0        # normalised observations are clipped to +-this
    # -- bookkeeping ----------------------------------------------------------------------------
    checkpoint_every: int = 1     # updates between atomic checkpoints (a kill loses at most this many)

    @property
    def n_envs(self) -> int:
        return max(self.n_workers, 1) * self.envs_per_worker

    @property
    def batch_size(self) -> int:
        return self.n_envs * self.n_steps

    def to_dict(self) -> dict:
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "PPOConfig":
        known = {f.name for f in fields(cls)}
        d = {k: v for k, v in d.items() if k in known}
        if "hidden" in d:
            d["hidden"] = tuple(d["hidden"])
        return cls(**d)


# Why the fast preset penalises entropy: the thrust curve is convex, so under exploration noise
# the mean thrust exceeds the thrust at the mean action (Jensen). A policy that hovers with noise
# sinks when deployed deterministically (the Beta mean): measured 5-6 cm low in z after 1.5 M
# steps with ent_coef=0, about 1 cm with -0.005 (bench/time_to_hover.py).
PRESETS = {
    # Ours: small batches, many updates; tuned to reach the hover criterion in about a minute.
    "fast": PPOConfig(),
    # Thesis Table 4.1 / Appendix B.1 (Tensorforce): 1024 episodes of 250 steps per batch,
    # 50 optimisation steps on 10 % subsamples (= 5 passes of 10 minibatches), Adam 1e-3,
    # discount 0.99, entropy 0.01, clip 0.2, no GAE, critic fitted with 5 Adam steps per update.
    "thesis": PPOConfig(envs_per_worker=128, n_steps=1000, gae_lambda=1.0, learning_rate=1e-3,
                        anneal_lr=False, update_epochs=5, num_minibatches=10, ent_coef=0.01,
                        value_steps=5, total_steps=20_000_000),
}


def preset(name: str, **overrides) -> PPOConfig:
    if name not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {name!r}")
    return replace(PRESETS[name], **overrides)
