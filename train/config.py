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
    moving_target_fraction: float = 0.0  # of training episodes, chasing a moving target (0: fixed)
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
    smooth_coef: float = 0.5      # weight of the squared step-to-step change of the Beta mean (CAPS)
    thrust_shift: bool = True     # explore with Beta samples shifted so mean thrust = thrust of the mean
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
        d = {**LEGACY, **{k: v for k, v in d.items() if k in known}}
        if "hidden" in d:
            d["hidden"] = tuple(d["hidden"])
        return cls(**d)


LEGACY = {"smooth_coef": 0.0, "thrust_shift": False}
"""Options added after the first checkpoints were written, with the behaviour those had."""

# Why the fast preset departs from plain PPO in three places (measured on one rp seed-0 run of
# 1.5 M steps, deterministic hover from the target, |steady-state error| x/y/z):
# - thrust_shift: the thrust curve is convex, so zero-mean exploration noise raises the mean
#   thrust (Jensen); a policy that hovers under noise then sinks when deployed as its Beta mean
#   (2.5 cm low in z with smooth_coef alone). Shifted samples remove the gap: 0.004/0.001/0.010 m.
# - smooth_coef: without it the deterministic policy chatters at the 10 Hz Nyquist rate (hover
#   PWM std 30 %, invisible to the thesis reward); with 0.5 the PWM std is below 2 %.
# - ent_coef < 0: a mild entropy penalty narrows the Beta; stronger ones (-0.05 and beyond)
#   destabilised training in our runs.
PRESETS = {
    # Ours: small batches, many updates; tuned to reach the hover criterion in about a minute.
    "fast": PPOConfig(),
    # Thesis Table 4.1 / Appendix B.1 (Tensorforce): 1024 episodes of 250 steps per batch,
    # 50 optimisation steps on 10 % subsamples (= 5 passes of 10 minibatches), Adam 1e-3,
    # discount 0.99, entropy 0.01, clip 0.2, no GAE, critic fitted with 5 Adam steps per update.
    "thesis": PPOConfig(envs_per_worker=128, n_steps=1000, gae_lambda=1.0, learning_rate=1e-3,
                        anneal_lr=False, update_epochs=5, num_minibatches=10, ent_coef=0.01,
                        value_steps=5, total_steps=20_000_000, smooth_coef=0.0, thrust_shift=False),
}


def preset(name: str, **overrides) -> PPOConfig:
    if name not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {name!r}")
    return replace(PRESETS[name], **overrides)
