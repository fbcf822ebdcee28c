"""Scoring a policy on the reacher: returns, final distance, success, and the imitation ratio (eq. (15)).

Every method is scored on the same targets: evaluation episodes use fixed env seeds
(``EVAL_SEED + i`` for episode i), disjoint from training seeds and from the seeds experts use
to select their best checkpoint (``SELECT_SEED``).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import numpy as np

from ..sim.envs import EPISODE_STEPS, SUCCESS_DISTANCE, BatchedReacherEnv, clip_actions

EVAL_SEED = 1_000_000
"""First env seed of the held-out evaluation episodes (100 by default)."""
SELECT_SEED = 2_000_000
"""First env seed of the episodes experts use to pick their best checkpoint (a separate target set)."""
EVAL_EPISODES = 100
"""The paper averages 20 episodes; 20-episode means of one policy differ from 100-episode ones by up to 4.5."""

Policy = Callable[[np.ndarray], np.ndarray]
"""Maps a batch of observations (K, 3N + 6) to actions (K, N)."""


@dataclasses.dataclass(frozen=True)
class Score:
    """Mean over episodes of a policy's true performance."""

    episodes: int
    ret: float
    """Mean cumulative true reward (the paper's 'cumulative reward')."""
    ret_std: float
    ret_dist: float
    """The distance part of the return, −Σ‖fingertip − target‖."""
    ret_ctrl: float
    """The control part of the return, −Σ Σa²."""
    final_distance: float
    """Mean fingertip–target distance after the last step."""
    success_rate: float
    """Fraction of episodes whose final distance is below SUCCESS_DISTANCE (0.02)."""

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


def rollout(policy: Policy, num_joints: int, episodes: int = EVAL_EPISODES,
            seed: int = EVAL_SEED) -> tuple[Score, np.ndarray]:
    """Roll ``policy`` out for ``episodes`` 50-step episodes (all at once) on env seeds seed, seed + 1, ...: its
    score and the states it reached, (50, episodes, 3N + 6), the state after each step."""
    envs = BatchedReacherEnv(episodes, num_joints)
    obs, _ = envs.reset(seed=seed)
    ret, dist, ctrl = np.zeros(episodes), np.zeros(episodes), np.zeros(episodes)
    states = np.empty((EPISODE_STEPS, *obs.shape))
    for t in range(EPISODE_STEPS):
        actions = clip_actions(np.asarray(policy(obs), dtype=np.float64))
        obs, reward, _, _, info = envs.step(actions)
        states[t] = info.get("final_obs", obs)  # the last step's: before the autoreset
        ret += reward
        dist += info["reward_dist"]
        ctrl += info["reward_ctrl"]
    final = info["distance"]
    score = Score(episodes, float(ret.mean()), float(ret.std()), float(dist.mean()), float(ctrl.mean()),
                  float(final.mean()), float((final < SUCCESS_DISTANCE).mean()))
    return score, states


def evaluate(policy: Policy, num_joints: int, episodes: int = EVAL_EPISODES, seed: int = EVAL_SEED) -> Score:
    """The score of ``policy`` on ``episodes`` 50-step episodes on env seeds seed, seed + 1, ... (``rollout``)."""
    return rollout(policy, num_joints, episodes, seed)[0]


def random_policy(num_joints: int, seed: int = 0) -> Policy:
    """The paper's 'Random Agent': actions uniform in [-1, 1]."""
    rng = np.random.default_rng(seed)
    return lambda obs: rng.uniform(-1.0, 1.0, size=(obs.shape[0], num_joints))


def zero_policy(num_joints: int) -> Policy:
    """Do nothing: the arm stays near its start; it pays no control cost."""
    return lambda obs: np.zeros((obs.shape[0], num_joints))


@functools.lru_cache(maxsize=None)
def baselines(num_joints: int, episodes: int = EVAL_EPISODES, seed: int = EVAL_SEED) -> dict[str, Score]:
    """Random and zero-action scores on a body, on the evaluation targets (a pure function: cached)."""
    return {"random": evaluate(random_policy(num_joints), num_joints, episodes, seed),
            "zero": evaluate(zero_policy(num_joints), num_joints, episodes, seed)}


def imitation_ratio(r_method: float, r_expert: float, r_baseline: float) -> float:
    """Eq. (15): (R_method − R_baseline) / (R_expert − R_baseline).

    The paper's baseline is the random agent; with the zero-action policy as baseline a
    do-nothing agent scores 0 (under the random baseline it already scores ≈ 80% on reacher).
    """
    if not r_expert > r_baseline:
        raise ValueError(f"imitation_ratio needs R_expert > R_baseline, got R_expert={r_expert}, R_baseline={r_baseline}")
    return (r_method - r_baseline) / (r_expert - r_baseline)
