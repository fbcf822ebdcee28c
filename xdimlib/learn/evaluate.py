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

from ..core.budgets import EVAL_EPISODES
from ..sim import swimmer
from ..sim.base import BatchedMujocoEnv
from ..sim.envs import EPISODE_STEPS, SUCCESS_DISTANCE, BatchedReacherEnv, clip_actions
from ..sim.families import get_family

EVAL_SEED = 1_000_000
"""First env seed of the held-out evaluation episodes (100 by default)."""
SELECT_SEED = 2_000_000
"""First env seed of the episodes experts use to pick their best checkpoint (a separate target set)."""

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


@dataclasses.dataclass(frozen=True)
class Episodes:
    """A batch of whole episodes, stepped together: what a family's score is made of."""

    states: np.ndarray
    """(T, E, D) the state after each step (the last step's before the autoreset)."""
    returns: np.ndarray
    """(E,) each episode's return."""
    parts: dict[str, np.ndarray]
    """(E,) each named ``info`` key summed over the episode (the parts of the return)."""
    start: tuple[np.ndarray, dict[str, np.ndarray]]
    """The observations and ``info`` of the reset."""
    end: dict[str, np.ndarray]
    """The last step's ``info``."""


def run_episodes(policy: Policy, envs: BatchedMujocoEnv, steps: int, seed: int, parts: tuple[str, ...]) -> Episodes:
    """Roll ``policy`` out in ``envs`` for ``steps`` steps from ``reset(seed=seed)``: env i starts on seed + i."""
    obs, info = envs.reset(seed=seed)
    start = (obs, info)
    returns, sums = np.zeros(envs.num_envs), {key: np.zeros(envs.num_envs) for key in parts}
    states = np.empty((steps, *obs.shape))
    for t in range(steps):
        actions = clip_actions(np.asarray(policy(obs), dtype=np.float64))
        obs, reward, _, _, info = envs.step(actions)
        states[t] = info.get("final_obs", obs)  # the last step's: before the autoreset
        returns += reward
        for key in parts:
            sums[key] += info[key]
    return Episodes(states, returns, sums, start, info)


def rollout(policy: Policy, num_joints: int, episodes: int = EVAL_EPISODES,
            seed: int = EVAL_SEED) -> tuple[Score, np.ndarray]:
    """Roll ``policy`` out for ``episodes`` 50-step episodes (all at once) on env seeds seed, seed + 1, ...: its
    score and the states it reached, (50, episodes, 3N + 6), the state after each step."""
    e = run_episodes(policy, BatchedReacherEnv(episodes, num_joints), EPISODE_STEPS, seed,
                     ("reward_dist", "reward_ctrl"))
    final = e.end["distance"]
    score = Score(episodes, float(e.returns.mean()), float(e.returns.std()), float(e.parts["reward_dist"].mean()),
                  float(e.parts["reward_ctrl"].mean()), float(final.mean()), float((final < SUCCESS_DISTANCE).mean()))
    return score, e.states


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
    e = run_episodes(policy, swimmer.BatchedSwimmerEnv(episodes, num_links), swimmer.EPISODE_STEPS, seed,
                     ("reward_forward", "reward_ctrl"))

    def centre(obs: np.ndarray, info: dict[str, np.ndarray]) -> np.ndarray:
        return swimmer.com_position(np.stack([info["x_position"], info["y_position"]], -1), obs, num_links)

    travelled = centre(e.states[-1], e.end) - centre(*e.start)
    score = SwimmerScore(episodes, float(e.returns.mean()), float(e.returns.std()),
                         float(e.parts["reward_forward"].mean()), float(e.parts["reward_ctrl"].mean()),
                         float(travelled[:, 0].mean()))
    return score, e.states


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
