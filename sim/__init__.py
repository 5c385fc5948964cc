"""Simulation: the PyBullet AR.Drone 2.0, its tasks, and the Gymnasium environments."""

import gymnasium as _gym

for _id, _kwargs in (("quadpilot/Hover-v0", {"trajectory": "fixed", "random_start": True}),
                     ("quadpilot/Track-v0", {"trajectory": "fixed", "random_start": False})):
    if _id not in _gym.registry:
        _gym.register(id=_id, entry_point="quadpilot.sim.env:QuadEnv", kwargs=_kwargs)
