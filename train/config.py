"""Every PPO hyperparameter in one dataclass, with its default and meaning, and the presets."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

ACTIVATIONS = ("tanh", "relu")
"""Hidden activations the actor and critic support (train.policy builds them)."""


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
    clip_coef: float = 0.2  # likelihood-ratio clipping
    ent_coef: float = (
        -0.005
    )  # entropy bonus; negative = a penalty that narrows the Beta (see below)
    smooth_coef: float = 0.5  # weight of the squared step-to-step change of the Beta mean (CAPS)
    thrust_shift: bool = (
        True  # explore with Beta samples shifted so mean thrust = thrust of the mean
    )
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
    checkpoint_every: int = 1  # updates between atomic checkpoints (a kill loses at most this many)
    torch_threads: int = 1        # learner's torch threads while training (see below)

    def validate(self) -> "PPOConfig":
        """Raise ValueError naming the first field outside what it takes (see `field_rule`)."""
        for f in fields(self):
            check_field(f.name, getattr(self, f.name))
        return self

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


_COUNTS_FROM_0 = {"n_workers", "value_steps"}
_FRACTIONS = {"gamma", "gae_lambda", "wide_start_fraction", "moving_target_fraction"}
_NON_NEGATIVE = {"vf_coef", "smooth_coef"}
_ANY_SIGN = {"ent_coef"}


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v) -> bool:
    return (_is_int(v) or isinstance(v, float)) and math.isfinite(v)


def field_rule(name: str) -> tuple[str, object]:
    """(what PPOConfig field `name` takes, in words; a check of one value)."""
    kind = {f.name: f.type for f in fields(PPOConfig)}[name]
    if kind == "bool":
        return "true or false", lambda v: isinstance(v, bool)
    if kind == "str":
        return f"one of {', '.join(ACTIVATIONS)}", lambda v: v in ACTIVATIONS
    if kind == "tuple[int, ...]":
        return ("a non-empty list of integers >= 1, e.g. [64, 64]",
                lambda v: isinstance(v, (list, tuple)) and len(v) > 0
                and all(_is_int(x) and x >= 1 for x in v))
    if kind == "int":
        low = 0 if name in _COUNTS_FROM_0 else 1
        return f"an integer >= {low}", lambda v: _is_int(v) and v >= low
    if kind == "float | None":
        return "null or a number > 0", lambda v: v is None or (_is_number(v) and v > 0)
    if name in _FRACTIONS:
        return "a number in [0, 1]", lambda v: _is_number(v) and 0 <= v <= 1
    if name in _NON_NEGATIVE:
        return "a number >= 0", lambda v: _is_number(v) and v >= 0
    if name in _ANY_SIGN:
        return "a finite number", _is_number
    return "a number > 0", lambda v: _is_number(v) and v > 0


def check_field(name: str, value):
    """`value` as field `name` holds it (an integer given for a float field becomes a float);
    ValueError naming the field and what it takes when it is outside that."""
    words, ok = field_rule(name)
    if not ok(value):
        raise ValueError(f"{name} takes {words}, got {value!r}")
    floats = {f.name for f in fields(PPOConfig) if f.type in ("float", "float | None")}
    return float(value) if name in floats and _is_int(value) else value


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
# torch_threads = 1: the learner's minibatches (1,024 x 21 into 64-64) are too small for torch's
# intra-op threads to pay; with two, ten updates of 64 x 64 steps took 66 s against 8 s with
# one on this 2-core machine under load, where the spinning threads fight the rollouts.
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
    return replace(PRESETS[name], **overrides).validate()
