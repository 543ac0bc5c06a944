"""Gymnasium environments over tracksim scenarios (the interface for learning-based controllers).

Importing this package registers ``tracksim/PathFollow-v0`` (:class:`tracksim.envs.path_follow.PathFollowEnv`)::

    import gymnasium as gym
    import tracksim.envs  # noqa: F401  (registers the ids)
    env = gym.make("tracksim/PathFollow-v0", scenario="sand-curved")
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

ENV_ID = "tracksim/PathFollow-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="tracksim.envs.path_follow:PathFollowEnv")

__all__ = ["ENV_ID"]
