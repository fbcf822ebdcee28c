"""The task families, one registry: what every family-independent part of the project (registration with
gymnasium, the expert trainer, evaluation, demonstrations, the benchmarks) asks of a family.

A family is a body of variable size (the reacher's joints, the swimmer's links) in one task. Adding one costs its
module (single env, batched env, layout, as ``envs`` and ``swimmer``) and one line in ``FAMILIES``. The module is
named by its path and imported on first use, so that ``import xdimlib`` registers the families with gymnasium
before MuJoCo loads.
"""

from __future__ import annotations

import dataclasses
import importlib
from typing import Any


@dataclasses.dataclass(frozen=True)
class TaskFamily:
    """One task family: where its envs live and what its bodies are called."""

    name: str
    """Its name in configs and on the command line ('reacher', 'swimmer')."""
    env_id: str
    """Its gymnasium id (single env; ``gym.make_vec`` gives the batched one)."""
    module: str
    """Its module in ``xdimlib.sim``, holding the three classes below."""
    single: str
    """The single env's class name."""
    batched: str
    """The batched env's class name (``num_envs`` first, then the body's size)."""
    layout: str
    """The layout's class name: which observation dims belong to which joint, and which are common."""
    size: str
    """The keyword of a body's size: 'num_joints' or 'num_links'."""
    sizes: range
    """Every body's size, smallest first (``check_size`` accepts these)."""
    unit: str
    """What the size counts, in words ('joints', 'links')."""
    episode_steps: int
    """Env steps an episode lasts (then truncated)."""
    reference: str
    """The gymnasium env our smallest body reproduces (its benchmarks run beside it)."""

    def _get(self, name: str) -> Any:
        return getattr(importlib.import_module(f"xdimlib.sim.{self.module}"), name)

    def check_size(self, value: object, name: str | None = None) -> int:
        """A body's size, checked against the family's range (an int, or one clear ValueError naming ``name``)."""
        return self._get(self.layout).check_size(value, name or self.unit)

    def layout_class(self) -> Any:
        """The layout class (``shaping.LayoutOf``: a body's size → its ``shaping.Layout``)."""
        return self._get(self.layout)

    def make_layout(self, size: int) -> Any:
        """The layout of the body of ``size`` (``shaping.Layout``)."""
        return self.layout_class()(size)

    def make_batched(self, num_envs: int, size: int, **kwargs: Any) -> Any:
        """``num_envs`` bodies of ``size`` stepped together (a ``base.BatchedMujocoEnv``)."""
        return self._get(self.batched)(num_envs, size, **kwargs)

    def make_single(self, size: int, **kwargs: Any) -> Any:
        """One body of ``size`` (a ``base.MujocoEnv``; ``render_mode="rgb_array"`` renders it)."""
        return self._get(self.single)(size, **kwargs)

    def entry_points(self) -> tuple[str, str]:
        """gymnasium's entry points of the single and the batched env."""
        return f"xdimlib.sim.{self.module}:{self.single}", f"xdimlib.sim.{self.module}:{self.batched}"


FAMILIES = {
    "reacher": TaskFamily("reacher", "xdimlib/Reacher-v0", "envs", "ReacherEnv", "BatchedReacherEnv", "StateLayout",
                          "num_joints", range(2, 7), "joints", 50, "Reacher-v5"),
    "swimmer": TaskFamily("swimmer", "xdimlib/Swimmer-v0", "swimmer", "SwimmerEnv", "BatchedSwimmerEnv",
                          "SwimmerLayout", "num_links", range(3, 7), "links", 1000, "Swimmer-v5"),
}
"""Every task family, by name (the reacher first: the paper's, and every config's default)."""


def get_family(name: object, flag: str = "family") -> TaskFamily:
    """The family called ``name``; one clear ValueError naming ``flag`` otherwise."""
    if name not in FAMILIES:
        raise ValueError(f"{flag} must be one of {', '.join(FAMILIES)}, got {name!r}")
    return FAMILIES[name]  # type: ignore[index]
