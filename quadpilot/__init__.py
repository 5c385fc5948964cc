"""quadpilot: learned quadrotor position control, from PyBullet to bit-exact C over MAVLink.

`import quadpilot` registers the Gymnasium environments `quadpilot/Hover-v0` and
`quadpilot/Track-v0`; `quadpilot.load_policy(path)` gives a trained policy as a callable. Both
are light: torch is imported when a policy is loaded, PyBullet when an env is made.
"""

from quadpilot import sim as sim  # importing it registers the Gymnasium ids
from quadpilot.base.resources import shipped_policy

ENV_IDS = ("quadpilot/Hover-v0", "quadpilot/Track-v0")

__all__ = ["ENV_IDS", "load_policy", "shipped_policy"]


def load_policy(path=None):
    """The policy in checkpoint `path` (default: the shipped policy): a callable obs -> motor
    PWM in percent (0..100), with `as_action()` for the envs' [0, 1] actions."""
    from quadpilot.policy_api import load_policy as load
    return load(path)
