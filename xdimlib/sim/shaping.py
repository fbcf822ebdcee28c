"""State shaping (paper eq. (8), (14)): give an M-joint state the L-joint layout.

A value v is inserted into the missing joints' slots of every per-joint group (the reacher's cos, sin and
velocity; the swimmer's angle and velocity); the common dims are left alone. ``M == L`` is the identity
(same-dimension imitation). Works on numpy arrays and torch tensors, for any task family whose layout says where its
groups and common dims are (:class:`Layout`; ``layout=StateLayout``, the reacher's, by default).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Sequence
from typing import ClassVar, Protocol, Union

import numpy as np
import torch

from .envs import StateLayout

Array = Union[np.ndarray, torch.Tensor]
SlotSpec = Union[int, tuple[int, ...], str]
ValueSpec = Union[float, str]
GroupValues = tuple[float, ...]
"""One inserted value per per-joint group, e.g. the reacher's (cos, sin, vel)."""


class Layout(Protocol):
    """What state shaping reads of a body's observation layout (``StateLayout``, ``swimmer.SwimmerLayout``)."""

    GROUPS: ClassVar[tuple[str, ...]]
    AT_REST: ClassVar[GroupValues]
    """Each group's value for a joint at rest (θ = 0, no velocity): the ``insert_value='on-manifold'`` option."""

    @property
    def num_joints(self) -> int: ...
    @property
    def dim(self) -> int: ...
    @property
    def common(self) -> np.ndarray: ...
    def group(self, name: str) -> np.ndarray: ...
    def joint(self, j: int) -> np.ndarray: ...

    @staticmethod
    def check_size(value: object, name: str) -> int:
        """The body size the layout is made from (the reacher's joints, the swimmer's links), checked."""
        ...


LayoutOf = Callable[[int], Layout]
"""A task family's layout class: a body size → its layout."""
VALUE_NAMES = ("random", "fixed-random", "on-manifold")
RANDOM_SLOT_TABLE = 4096
"""'random' slots are drawn once per run into a table indexed by episode id modulo this size."""


def resolve_slots(insert_slot: SlotSpec, expert_joints: int, agent_joints: int,
                  layout: LayoutOf = StateLayout) -> tuple[int, ...] | str:
    """Normalise ``insert_slot`` to the one-based slots of the joints the L-sized layout has and the M-sized one
    lacks, or 'random'.

    An int k means the contiguous slots k, k+1, ..., k + L − M − 1 (for 3 → 2, slot 3 is eq. (14)).
    """
    big = layout.check_size(expert_joints, "expert_joints")
    small = layout.check_size(agent_joints, "agent_joints")
    if small > big:
        raise ValueError(f"agent_joints={small} must not exceed expert_joints={big} (state shaping only adds dims)")
    L = layout(big).num_joints
    k = L - layout(small).num_joints
    if k == 0:
        return ()  # same-dimension imitation: nothing is inserted
    if insert_slot == "random":
        return "random"
    if isinstance(insert_slot, str):
        raise ValueError(f"insert_slot must be a joint number 1..{L}, a tuple of them, or 'random'; got {insert_slot!r}")
    slots = tuple(range(insert_slot, insert_slot + k)) if isinstance(insert_slot, (int, np.integer)) else tuple(insert_slot)
    if len(slots) != k:
        raise ValueError(f"insert_slot must name {k} slots for {big} → {small} joints, got {insert_slot!r}")
    if any(not isinstance(s, (int, np.integer)) or not 1 <= s <= L for s in slots) or len(set(slots)) != k:
        raise ValueError(f"insert_slot must be distinct joints in 1..{L}, got {insert_slot!r}")
    return tuple(sorted(int(s) for s in slots))


def check_value(insert_value: ValueSpec) -> ValueSpec:
    if insert_value in VALUE_NAMES:
        return insert_value
    if isinstance(insert_value, (str, bool)) or not isinstance(insert_value, (int, float, np.floating, np.integer)):
        raise ValueError(f"insert_value must be a number, 'fixed-random', 'random' or 'on-manifold', "
                         f"got {insert_value!r}")
    if not math.isfinite(insert_value):
        raise ValueError(f"insert_value must be finite, got {insert_value!r}")
    return float(insert_value)


def gather_index(slots: np.ndarray, expert: Layout, agent: Layout) -> np.ndarray:
    """Gather indices into ``[obs_M, v_0, v_1, ...]`` (one value appended per group) that build the L-sized state,
    per row of ``slots``.

    ``slots`` has shape (..., L − M) with one-based inserted slots; the result has shape (..., expert.dim): a group's
    dim of an inserted slot points at that group's appended value, of another slot at TA's joint that fills it, and
    the common dims at TA's.
    """
    mask = np.zeros(slots.shape[:-1] + (expert.num_joints,), dtype=bool)
    np.put_along_axis(mask, slots - 1, True, axis=-1)
    rank = np.cumsum(~mask, axis=-1) - 1  # which of TA's joints fills each non-inserted slot
    index = np.empty(slots.shape[:-1] + (expert.dim,), dtype=np.int64)
    for g, name in enumerate(expert.GROUPS):
        index[..., expert.group(name)] = np.where(mask, agent.dim + g, agent.group(name)[rank])
    index[..., expert.common] = agent.common
    return index


def shape_state(obs: Array, expert_joints: int, agent_joints: int, slots: Sequence[int] | np.ndarray,
                value: float | Array | GroupValues = 0.0, layout: LayoutOf = StateLayout) -> Array:
    """Eq. (8)/(14): insert ``value`` at ``slots`` of each per-joint group of an M-sized state.

    Args:
        obs: (..., layout(M).dim) TA states, numpy or torch (the reacher's 3M + 6).
        expert_joints: L, the size of the layout to produce (joints of a reacher, links of a swimmer).
        agent_joints: M ≤ L, the size of ``obs``'s body.
        slots: the one-based joint slots of the L layout that M's lacks, or an int array (..., L − M) giving
            each row its own slots.
        value: the inserted constant, an array (...) giving each row its own value, or a tuple of one constant
            per group (``layout.AT_REST`` inserts a joint at rest).

    Returns:
        (..., layout(L).dim) states of the same type as ``obs``.
    """
    expert, agent = layout(expert_joints), layout(agent_joints)
    if obs.shape[-1] != agent.dim:
        raise ValueError(f"obs has width {obs.shape[-1]}, expected {agent.dim} for agent_joints={agent_joints}")
    k = expert.num_joints - agent.num_joints
    if k == 0:
        return obs
    slots_arr = np.asarray(slots, dtype=np.int64)
    if slots_arr.shape[-1] != k:
        raise ValueError(f"slots must have L − M = {k} entries per row, got shape {slots_arr.shape}")
    if slots_arr.min() < 1 or slots_arr.max() > expert.num_joints:
        raise ValueError(f"slots must lie in 1..{expert.num_joints}, got {slots_arr.tolist()}")
    batch, groups = obs.shape[:-1], len(expert.GROUPS)
    idx = gather_index(slots_arr, expert, agent)
    per_group = isinstance(value, tuple)
    if isinstance(obs, torch.Tensor):
        v = torch.as_tensor(value, dtype=obs.dtype, device=obs.device)
        v = v.expand(batch + (groups,)) if per_group else v.expand(batch).unsqueeze(-1).expand(batch + (groups,))
        ext = torch.cat([obs, v], dim=-1)
        index = torch.as_tensor(np.broadcast_to(idx, batch + idx.shape[-1:]).copy(), device=obs.device)
        return torch.gather(ext, -1, index)
    v = np.asarray(value, dtype=obs.dtype)
    v = np.broadcast_to(v, batch + (groups,)) if per_group else np.broadcast_to(np.broadcast_to(v, batch)[..., None],
                                                                                batch + (groups,))
    ext = np.concatenate([obs, v], axis=-1)
    return np.take_along_axis(ext, np.broadcast_to(idx, batch + idx.shape[-1:]), axis=-1)


@dataclasses.dataclass
class StateShaper:
    """Shapes a run's TA states with its slot and value settings (Tables II and III).

    ``insert_slot``: joint slots (int or tuple) or 'random' (a slot re-drawn for each episode).
    ``insert_value``: a constant, 'fixed-random' (one U(0, 1) value drawn per run), 'random'
    (U(0, 1) drawn per state) or 'on-manifold' (``layout.AT_REST``: the reacher's cos 1, sin 0, θ̇ 0, a joint at
    θ = 0, beyond the paper). Random draws come from ``seed`` (a run's ``shaping`` stream); nothing uses global RNG
    state. ``layout``: the task family's layout class (the reacher's by default).
    """

    expert_joints: int
    agent_joints: int
    insert_slot: SlotSpec = 1
    insert_value: ValueSpec = 0.0
    seed: int = 0
    layout: LayoutOf = StateLayout

    def __post_init__(self) -> None:
        self._slots = resolve_slots(self.insert_slot, self.expert_joints, self.agent_joints, self.layout)
        value = check_value(self.insert_value)
        self._rng = np.random.default_rng(self.seed)
        L = self.layout(self.expert_joints).num_joints
        k = L - self.layout(self.agent_joints).num_joints
        self._table = np.stack([np.sort(self._rng.choice(L, size=k, replace=False)) + 1
                                for _ in range(RANDOM_SLOT_TABLE)]) if self._slots == "random" else None
        if value == "fixed-random":
            self._value: ValueSpec | GroupValues = float(self._rng.uniform())
        elif value == "on-manifold":
            self._value = self.layout.AT_REST
        else:
            self._value = value

    def rng_state(self) -> str:
        """The draw state of the 'random' value (for checkpoints), as JSON."""
        return json.dumps(self._rng.bit_generator.state)

    def set_rng_state(self, state: str) -> None:
        self._rng.bit_generator.state = json.loads(state)

    @property
    def identity(self) -> bool:
        return self.expert_joints == self.agent_joints

    def inserted(self) -> np.ndarray:
        """The L-joint layout's dims this shaper fills with its value (every joint group of each inserted slot);
        only for fixed slots."""
        if self._slots == "random":
            raise ValueError("insert_slot='random' inserts into other dims in every episode")
        L = self.layout(self.expert_joints)
        return np.sort(np.concatenate([L.joint(k) for k in self._slots] or [np.zeros(0, np.int64)]))

    def __call__(self, obs: Array, episode: np.ndarray | None = None) -> Array:
        """Shape ``obs`` (..., layout(M).dim); ``episode`` (...) ids pick each row's slot when 'random'."""
        if self.identity:
            return obs
        if self._table is not None:
            if episode is None:
                raise ValueError("insert_slot='random' needs the episode id of every state")
            slots = self._table[np.asarray(episode) % RANDOM_SLOT_TABLE]
        else:
            slots = self._slots
        value = self._rng.uniform(size=obs.shape[:-1]) if self._value == "random" else self._value
        return shape_state(obs, self.expert_joints, self.agent_joints, slots, value, self.layout)


def in_layout(obs: np.ndarray, joints: int, expert_joints: int, insert_slot: SlotSpec = 1,
              insert_value: ValueSpec = "on-manifold", layout: LayoutOf = StateLayout) -> np.ndarray:
    """A ``joints``-joint arm's states (..., 3J + 6) in the L-joint layout (``expert_joints``): shaped as TA's are
    (eq. (8), (14); ``insert_slot`` and ``insert_value``) where it has fewer joints, at its base
    (``StateLayout.base_joints``: its last joints dropped) where it has more."""
    if joints < expert_joints:
        return StateShaper(expert_joints, joints, insert_slot, insert_value, layout=layout)(obs)
    return obs[..., layout(joints).base_joints(expert_joints)]
