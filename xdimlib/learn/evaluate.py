"""Scoring a policy on a task family: returns, the task's outcome, and the imitation ratio (eq. (15)).

The reacher's outcome is the final fingertip–target distance and success; the swimmer's, the distance its
centre of mass travels forward. Every method is scored on the same episodes: evaluation episodes use fixed env
seeds (``EVAL_SEED + i`` for episode i), disjoint from training seeds and from the seeds experts use to select
their best checkpoint (``SELECT_SEED``).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import numpy as np

from ..sim import swimmer
from ..sim.envs import EPISODE_STEPS, SUCCESS_DISTANCE, BatchedReacherEnv, clip_actions
from ..sim.families import get_family

EVAL_SEED = 1_000_000
"""First env seed of the held-out evaluation episodes (100 by default)."""
SELECT_SEED = 2_000_000
"""First env seed of the episodes experts use to pick their best checkpoint (a separate target set)."""
EVAL_EPISODES = 100
"""The paper averages 20 episodes; 20-episode means of one policy differ from 100-episode ones by up to 4.5."""

Policy = Callable[[np.ndarray], np.ndarray]
"""Maps a batch of observations (K, D) to actions (K, A) (the reacher's D = 3N + 6, A = N)."""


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


@dataclasses.dataclass(frozen=True)
class SwimmerScore:
    """Mean over episodes of a swimmer policy's true performance."""

    episodes: int
    ret: float
    """Mean cumulative true reward (Swimmer-v5's: Σ forward velocity of the front − 1e-4 Σ a²)."""
    ret_std: float
    ret_forward: float
    """The forward part of the return, Σ ẋ_front."""
    ret_ctrl: float
    """The control part of the return, −1e-4 Σ Σa²."""
    forward_distance: float
    """Mean distance the centre of mass travels along x over an episode (the task's outcome)."""

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


def swimmer_rollout(policy: Policy, num_links: int, episodes: int = EVAL_EPISODES,
                    seed: int = EVAL_SEED) -> tuple[SwimmerScore, np.ndarray]:
    """Roll ``policy`` out for ``episodes`` 1000-step swimmer episodes (all at once) on env seeds seed, seed + 1,
    ...: its score and the states it reached, (1000, episodes, 2N + 2), the state after each step."""
    envs = swimmer.BatchedSwimmerEnv(episodes, num_links)
    obs, info = envs.reset(seed=seed)
    start = swimmer.com_position(np.stack([info["x_position"], info["y_position"]], -1), obs, num_links)
    ret, forward, ctrl = np.zeros(episodes), np.zeros(episodes), np.zeros(episodes)
    states = np.empty((swimmer.EPISODE_STEPS, *obs.shape))
    for t in range(swimmer.EPISODE_STEPS):
        actions = clip_actions(np.asarray(policy(obs), dtype=np.float64))
        obs, reward, _, _, info = envs.step(actions)
        states[t] = info.get("final_obs", obs)  # the last step's: before the autoreset
        ret += reward
        forward += info["reward_forward"]
        ctrl += info["reward_ctrl"]
    end = swimmer.com_position(np.stack([info["x_position"], info["y_position"]], -1), states[-1], num_links)
    score = SwimmerScore(episodes, float(ret.mean()), float(ret.std()), float(forward.mean()), float(ctrl.mean()),
                         float((end - start)[:, 0].mean()))
    return score, states


ROLLOUTS: dict[str, Callable[..., tuple]] = {"reacher": rollout, "swimmer": swimmer_rollout}
"""Each task family's scoring rollout (``sim.families.FAMILIES``): (policy, size, episodes, seed) → (score, states)."""


def evaluate(policy: Policy, size: int, episodes: int = EVAL_EPISODES, seed: int = EVAL_SEED,
             family: str = "reacher") -> Score | SwimmerScore:
    """The score of ``policy`` on ``episodes`` episodes of the ``family``'s body of ``size`` (the reacher's
    joints, the swimmer's links) on env seeds seed, seed + 1, ... (``ROLLOUTS``)."""
    return ROLLOUTS[get_family(family).name](policy, size, episodes, seed)[0]


def random_policy(action_dim: int, seed: int = 0) -> Policy:
    """The paper's 'Random Agent': actions uniform in [-1, 1]."""
    rng = np.random.default_rng(seed)
    return lambda obs: rng.uniform(-1.0, 1.0, size=(obs.shape[0], action_dim))


def zero_policy(action_dim: int) -> Policy:
    """Do nothing: the reacher's arm stays near its start, the swimmer drifts to rest; it pays no control cost."""
    return lambda obs: np.zeros((obs.shape[0], action_dim))


@functools.lru_cache(maxsize=None)
def baselines(size: int, episodes: int = EVAL_EPISODES, seed: int = EVAL_SEED,
              family: str = "reacher") -> dict[str, Score | SwimmerScore]:
    """Random and zero-action scores on a body, on the evaluation episodes (a pure function: cached)."""
    actions = get_family(family).make_layout(size).num_joints
    return {"random": evaluate(random_policy(actions), size, episodes, seed, family),
            "zero": evaluate(zero_policy(actions), size, episodes, seed, family)}


def imitation_ratio(r_method: float, r_expert: float, r_baseline: float) -> float:
    """Eq. (15): (R_method − R_baseline) / (R_expert − R_baseline).

    The paper's baseline is the random agent; with the zero-action policy as baseline a
    do-nothing agent scores 0 (under the random baseline it already scores ≈ 80% on reacher).
    """
    if not r_expert > r_baseline:
        raise ValueError(f"imitation_ratio needs R_expert > R_baseline, got R_expert={r_expert}, R_baseline={r_baseline}")
    return (r_method - r_baseline) / (r_expert - r_baseline)
