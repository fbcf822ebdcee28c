"""xdimlib: adversarial imitation between agents with different numbers of state dimensions.

Importing the package chooses the numerical code paths (``core.numerics``: the same bits on any x86-64 CPU with
AVX2) and registers the task families with gymnasium: the N-joint reacher as ``xdimlib/Reacher-v0``, the N-link
swimmer as ``xdimlib/Swimmer-v0``.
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

from .sim.families import FAMILIES


def _register() -> None:
    """Register every task family (``sim.families``) with gymnasium; its modules load on the first ``gym.make``."""
    for family in FAMILIES.values():
        if family.env_id not in gym.registry:
            single, batched = family.entry_points()
            gym.register(id=family.env_id, entry_point=single, vector_entry_point=batched,
                         max_episode_steps=family.episode_steps, disable_env_checker=True)


_register()
