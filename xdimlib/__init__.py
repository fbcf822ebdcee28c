"""xdimlib: adversarial imitation between agents with different numbers of state dimensions.

Importing the package registers the N-joint reacher with gymnasium as ``xdimlib/Reacher-v0``.
"""

import os

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"  # headless offscreen rendering; must be set before mujoco is imported

import gymnasium as gym

from .core.provenance import __version__  # noqa: F401  (xdimlib.__version__)

if "xdimlib/Reacher-v0" not in gym.registry:
    gym.register(
        id="xdimlib/Reacher-v0",
        entry_point="xdimlib.sim.envs:ReacherEnv",
        vector_entry_point="xdimlib.sim.envs:BatchedReacherEnv",
        max_episode_steps=50,  # envs.EPISODE_STEPS, as gymnasium's Reacher-v5 (the batched env truncates itself)
        disable_env_checker=True,
    )
