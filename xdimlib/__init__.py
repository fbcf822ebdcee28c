"""xdimlib: adversarial imitation between agents with different numbers of state dimensions.

Importing the package chooses the numerical code paths (``core.numerics``: the same bits on any x86-64 CPU with
AVX2) and registers the N-joint reacher with gymnasium as ``xdimlib/Reacher-v0``.
"""

import os
import signal
import sys


def _interrupted(signum: int, frame: object) -> None:
    print("xdim: interrupted before any work started", file=sys.stderr, flush=True)
    os._exit(130)


if os.path.basename(sys.argv[0]) == "xdim" or sys.argv[0] == "-m":
    # the command line (`xdim`, `python -m xdimlib...`): Ctrl-C while torch and mujoco load is one line, status
    # 130, not a traceback of the imports; ``cli.main`` gives Ctrl-C back to Python once they are loaded
    signal.signal(signal.SIGINT, _interrupted)

from .core import numerics

numerics.choose()  # the portable code paths, set before numpy and torch load

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"  # headless offscreen rendering; must be set before mujoco is imported

import gymnasium as gym

from .core.provenance import __version__  # noqa: F401  (xdimlib.__version__)

numerics.verify()

if "xdimlib/Reacher-v0" not in gym.registry:
    gym.register(
        id="xdimlib/Reacher-v0",
        entry_point="xdimlib.sim.envs:ReacherEnv",
        vector_entry_point="xdimlib.sim.envs:BatchedReacherEnv",
        max_episode_steps=50,  # envs.EPISODE_STEPS, as gymnasium's Reacher-v5 (the batched env truncates itself)
        disable_env_checker=True,
    )

if "xdimlib/Swimmer-v0" not in gym.registry:
    gym.register(
        id="xdimlib/Swimmer-v0",
        entry_point="xdimlib.sim.swimmer:SwimmerEnv",
        vector_entry_point="xdimlib.sim.swimmer:BatchedSwimmerEnv",
        max_episode_steps=1000,  # swimmer.EPISODE_STEPS, as gymnasium's Swimmer-v5 (the batched env truncates itself)
        disable_env_checker=True,
    )
