"""State shaping (paper eq. (8), (14)): give an M-joint state the L-joint layout.

A value v is inserted into the missing joints' slots of every per-joint group (cos, sin,
velocity); the common dims are left alone. ``M == L`` is the identity (same-dimension
imitation). Works on numpy arrays and torch tensors of shape (..., 3M + 6).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from typing import Union

import numpy as np
import torch

from .envs import StateLayout, check_num_joints

Array = Union[np.ndarray, torch.Tensor]
SlotSpec = Union[int, tuple[int, ...], str]
ValueSpec = Union[float, str]
GroupValues = tuple[float, float, float]
"""One inserted value per per-joint group: (cos, sin, vel)."""
ON_MANIFOLD: GroupValues = (1.0, 0.0, 0.0)
"""A joint a real arm can have (θ = 0, at rest): the ``insert_value='on-manifold'`` option."""
VALUE_NAMES = ("random", "fixed-random", "on-manifold")
RANDOM_SLOT_TABLE = 4096
"""'random' slots are drawn once per run into a table indexed by episode id modulo this size."""


def resolve_slots(insert_slot: SlotSpec, expert_joints: int, agent_joints: int) -> tuple[int, ...] | str:
    """Normalise ``insert_slot`` to L − M one-based slots of the L-joint layout, or 'random'.

    An int k means the contiguous slots k, k+1, ..., k + L − M − 1 (for 3 → 2, slot 3 is eq. (14)).
    """
    L = check_num_joints(expert_joints, "expert_joints")
    M = check_num_joints(agent_joints, "agent_joints")
    if M > L:
        raise ValueError(f"agent_joints={M} must not exceed expert_joints={L} (state shaping only adds dims)")
    k = L - M
    if k == 0:
        return ()  # same-dimension imitation: nothing is inserted
    if insert_slot == "random":
        return "random"
    if isinstance(insert_slot, str):
        raise ValueError(f"insert_slot must be a joint number 1..{L}, a tuple of them, or 'random'; got {insert_slot!r}")
    slots = tuple(range(insert_slot, insert_slot + k)) if isinstance(insert_slot, (int, np.integer)) else tuple(insert_slot)
    if len(slots) != k:
        raise ValueError(f"insert_slot must name {k} slots for {L} → {M} joints, got {insert_slot!r}")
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


def gather_index(slots: np.ndarray, expert_joints: int, agent_joints: int) -> np.ndarray:
    """Gather indices into ``[obs_M, v_cos, v_sin, v_vel]`` that build the L-joint state, per row of ``slots``.

    ``slots`` has shape (..., L − M) with one-based inserted slots; the result has shape
    (..., 3L + 6) and points at column 3M + 6 + g (the value appended for group g) for inserted slots.
    """
    L, M = expert_joints, agent_joints
    mask = np.zeros(slots.shape[:-1] + (L,), dtype=bool)
    np.put_along_axis(mask, slots - 1, True, axis=-1)
    rank = np.cumsum(~mask, axis=-1) - 1  # which of TA's joints fills each non-inserted slot
    v_col = 3 * M + 6
    groups = [np.where(mask, v_col + g, g * M + rank) for g in range(3)]
    common = np.broadcast_to(np.arange(3 * M, 3 * M + 6), slots.shape[:-1] + (6,))
    return np.concatenate(groups + [common], axis=-1)


def shape_state(obs: Array, expert_joints: int, agent_joints: int, slots: Sequence[int] | np.ndarray,
                value: float | Array | GroupValues = 0.0) -> Array:
    """Eq. (8)/(14): insert ``value`` at ``slots`` of each per-joint group of an M-joint state.

    Args:
        obs: (..., 3M + 6) TA states, numpy or torch.
        expert_joints: L, the joints of the layout to produce.
        agent_joints: M ≤ L, the joints of ``obs``.
        slots: L − M one-based joint slots of the L layout, or an int array (..., L − M) giving
            each row its own slots.
        value: the inserted constant, an array (...) giving each row its own value, or a tuple
            (cos, sin, vel) of one constant per group (``ON_MANIFOLD`` inserts a joint at θ = 0).

    Returns:
        (..., 3L + 6) states of the same type as ``obs``.
    """
    L, M = expert_joints, agent_joints
    width = StateLayout(M).dim
    if obs.shape[-1] != width:
        raise ValueError(f"obs has width {obs.shape[-1]}, expected 3*{M}+6={width} for agent_joints={M}")
    if L == M:
        return obs
    slots_arr = np.asarray(slots, dtype=np.int64)
    if slots_arr.shape[-1] != L - M:
        raise ValueError(f"slots must have L − M = {L - M} entries per row, got shape {slots_arr.shape}")
    if slots_arr.min() < 1 or slots_arr.max() > L:
        raise ValueError(f"slots must lie in 1..{L}, got {slots_arr.tolist()}")
    batch = obs.shape[:-1]
    idx = gather_index(slots_arr, L, M)
    per_group = isinstance(value, tuple)
    if isinstance(obs, torch.Tensor):
        v = torch.as_tensor(value, dtype=obs.dtype, device=obs.device)
        v = v.expand(batch + (3,)) if per_group else v.expand(batch).unsqueeze(-1).expand(batch + (3,))
        ext = torch.cat([obs, v], dim=-1)
        index = torch.as_tensor(np.broadcast_to(idx, batch + idx.shape[-1:]).copy(), device=obs.device)
        return torch.gather(ext, -1, index)
    v = np.asarray(value, dtype=obs.dtype)
    v = np.broadcast_to(v, batch + (3,)) if per_group else np.broadcast_to(np.broadcast_to(v, batch)[..., None],
                                                                           batch + (3,))
    ext = np.concatenate([obs, v], axis=-1)
    return np.take_along_axis(ext, np.broadcast_to(idx, batch + idx.shape[-1:]), axis=-1)


@dataclasses.dataclass
class StateShaper:
    """Shapes a run's TA states with its slot and value settings (Tables II and III).

    ``insert_slot``: joint slots (int or tuple) or 'random' (a slot re-drawn for each episode).
    ``insert_value``: a constant, 'fixed-random' (one U(0, 1) value drawn per run), 'random'
    (U(0, 1) drawn per state) or 'on-manifold' (cos 1, sin 0, θ̇ 0: a joint at θ = 0, beyond the paper). Random draws come from ``seed`` (a run's ``shaping`` stream); nothing
    uses global RNG state.
    """

    expert_joints: int
    agent_joints: int
    insert_slot: SlotSpec = 1
    insert_value: ValueSpec = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        self._slots = resolve_slots(self.insert_slot, self.expert_joints, self.agent_joints)
        value = check_value(self.insert_value)
        self._rng = np.random.default_rng(self.seed)
        k = self.expert_joints - self.agent_joints
        self._table = np.stack([np.sort(self._rng.choice(self.expert_joints, size=k, replace=False)) + 1
                                for _ in range(RANDOM_SLOT_TABLE)]) if self._slots == "random" else None
        if value == "fixed-random":
            self._value: ValueSpec | GroupValues = float(self._rng.uniform())
        elif value == "on-manifold":
            self._value = ON_MANIFOLD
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
        L = StateLayout(self.expert_joints)
        return np.sort(np.concatenate([L.joint(k) for k in self._slots] or [np.zeros(0, np.int64)]))

    def __call__(self, obs: Array, episode: np.ndarray | None = None) -> Array:
        """Shape ``obs`` (..., 3M + 6); ``episode`` (...) ids pick each row's slot when 'random'."""
        if self.identity:
            return obs
        if self._table is not None:
            if episode is None:
                raise ValueError("insert_slot='random' needs the episode id of every state")
            slots = self._table[np.asarray(episode) % RANDOM_SLOT_TABLE]
        else:
            slots = self._slots
        value = self._rng.uniform(size=obs.shape[:-1]) if self._value == "random" else self._value
        return shape_state(obs, self.expert_joints, self.agent_joints, slots, value)


def in_layout(obs: np.ndarray, joints: int, expert_joints: int, insert_slot: SlotSpec = 1,
              insert_value: ValueSpec = "on-manifold") -> np.ndarray:
    """A ``joints``-joint arm's states (..., 3J + 6) in the L-joint layout (``expert_joints``): shaped as TA's are
    (eq. (8), (14); ``insert_slot`` and ``insert_value``) where it has fewer joints, at its base
    (``StateLayout.base_joints``: its last joints dropped) where it has more."""
    if joints < expert_joints:
        return StateShaper(expert_joints, joints, insert_slot, insert_value)(obs)
    return obs[..., StateLayout(joints).base_joints(expert_joints)]
