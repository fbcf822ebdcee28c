"""PPO experts trained with the true reward, and their demonstrations D_SE (paper section V), on any task family
(``sim.families``: the reacher's bodies by default, the swimmer's).

An expert run folder (trained by ``runloop.train``) holds ``config.json``, ``metrics.csv``,
``checkpoint.pt`` while it runs, ``best.pt`` (the policy that scored best on the selection
targets), ``final.json`` (that policy on the 100 held-out evaluation episodes) and, once made,
``demos-<episodes>/`` (its demonstrations). PPO on this task often gets worse late in
training, so the best checkpoint, not the last, is the expert.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from ..core import options
from ..core.provenance import __version__
from ..core.seeds import EXPERT_STREAMS, streams
from ..core.storage import (
    CorruptFileError,
    arrays_sha256,
    file_sha256,
    load_checkpoint,
    load_npz,
    read_json,
    save_checkpoint,
    save_npz,
    write_json,
)
from ..sim.envs import clip_actions
from ..sim.families import get_family
from .evaluate import EVAL_EPISODES, SELECT_SEED, evaluate
from .ppo import PPO, Agent, PPOConfig, policy_fn
from .runloop import Schedule, train

DEMO_SEED = 3_000_000
"""First env seed of the demonstration episodes (disjoint from evaluation and selection seeds)."""
DEMO_EPISODES = 100
"""Trajectories in D_SE (paper: 100)."""


EXPERT_PPO = PPOConfig(hidden=128, gamma=0.98)
"""The experts' PPO: the imitation learners' settings with hidden layers of 128 instead of 64 and γ = 0.98
instead of the paper's 0.995 (a horizon 1/(1 − γ) of one 50-step episode; the imitation learners keep the
paper's γ). Returns on the 100 held-out episodes at 1.5M steps, seeds 0 / 1 / 2 (final distances):

- γ = 0.98: 2 joints −3.94 / −4.00 / −4.02, 3 joints −3.92 / −3.80 / −3.85 (0.016–0.021);
- γ = 0.99: 2 joints −4.11 / −4.10 / −3.98, 3 joints −4.14 / −3.99 / −4.11 (0.020–0.030);
- γ = 0.995: 2 joints −4.62 / −4.44 / −4.20, 3 joints −4.53 / −4.16 / −4.53 (0.037–0.040).

On 4 / 5 / 6 joints (3M steps, seed 0) γ = 0.98 gave −3.28 / −3.52 / −3.59, γ = 0.995 −4.26 / −4.85 / −4.94.

Variants at γ = 0.995 on 3 joints (seeds 0 / 1), none better than hidden 128: hidden 64 −5.48 / —, hidden 256
−4.46 / −4.35 (≈ 2× slower), minibatches of 800 −4.54 / −5.30, of 1600 −4.84 / —, of 400 at lr 3e-4 −4.71 / —,
hidden 128 with minibatches of 800 −5.18 / −4.39, with lr 1e-3 −5.09 / −5.11, with initial log-std −1
−4.32 / −4.85, with 128 arms −4.58 / −4.30, 20 epochs −4.87 / —, rollouts of 25 steps −8.60 / —."""


SWIMMER_PPO = PPOConfig(num_envs=4, num_steps=512, gamma=0.9999, gae_lambda=0.95, learning_rate=3e-4,
                        anneal_lr=False, minibatch_size=64, hidden=64, init_log_std=0.0, normalize_rewards=False)
"""The swimmers' experts: Stable-Baselines3's PPO as RL Zoo tunes it for Swimmer (γ = 0.9999; SB3's defaults
otherwise: 2048-transition rollouts, 10 epochs of 64-transition minibatches, lr 3e-4 held constant, λ = 0.95, 64-wide
layers, initial std 1, rewards not scaled), on our trainer. On the 3-link swimmer (seed 0, 1M steps) its best policy
returns 154 on the 100 held-out episodes (its centre of mass 5.9 forward); the reachers' expert settings with γ = 0.9999 stayed near 30–37 (one slow
undulation): as they are 37.6, with initial std 1 36.5, with minibatches of 400 36.3, with 16 envs × 200 steps and
minibatches of 200 at lr 3e-4 36 (``xdim bench expert`` compares it with Stable-Baselines3 itself)."""

FAMILY_EXPERTS = {"reacher": {"ppo": EXPERT_PPO}, "swimmer": {"ppo": SWIMMER_PPO, "select_episodes": 10}}
"""Each task family's ExpertConfig settings other than the reacher's defaults (``runs.expert_config`` applies
them): the swimmers' PPO, and 10 selection episodes (a 1000-step episode is 20 of the reacher's; a policy's
swimmer returns vary little between episodes)."""

LATER_FIELDS = {"family": "reacher", "eval_episodes": EVAL_EPISODES}
"""ExpertConfig's fields added after experts were cached, with the defaults those runs had (``to_dict``)."""

LEARNERS = {"expert": EXPERT_PPO, "imitation": PPOConfig()}
"""The PPO settings a true-reward run can train with: the experts' (``EXPERT_PPO``), or the imitation runs' own
learner (``AILConfig``'s ``PPOConfig``: hidden layers of 64, the paper's γ), which on the true reward tells what the
imitation's learner can reach in a budget without imitating (``xdim train-expert --learner imitation``)."""


@dataclasses.dataclass(frozen=True)
class ExpertConfig:
    """One PPO expert on a body of a task family."""

    joints: int
    """The body's size: its number of joints N (a reacher), of links (a swimmer)."""
    seed: int = 0
    """The run's seed (``seeds.EXPERT_STREAMS``: the training envs, and the networks and policy noise)."""
    total_steps: int = 1_500_000
    """Env steps of training."""
    ppo: PPOConfig = EXPERT_PPO
    """The PPO hyperparameters."""
    select_every: int = 100_000
    """Evaluate on the selection targets every this many steps and keep the best policy."""
    select_episodes: int = 50
    """Episodes of each selection evaluation (deterministic policy)."""
    eval_episodes: int = EVAL_EPISODES
    """Held-out episodes the best policy is scored on (the budget's, ``Budget.eval_episodes_for``)."""
    family: str = "reacher"
    """The task family (``sim.families.FAMILIES``); a family other than the reacher takes its PPO and selection
    episodes from ``FAMILY_EXPERTS`` (``runs.expert_config`` does)."""
    checkpoint_every: int = 250_000
    """At most this many steps between resumable checkpoints; there is one every fifth of the run at least, so a
    resumed run loses at most a fifth of it (saving one takes no random draws: the result is the same)."""

    @property
    def checkpoint_interval(self) -> int:
        """The steps between checkpoints: ``checkpoint_every``, or a fifth of the run where that is less."""
        return max(1, min(self.checkpoint_every, self.total_steps // 5))

    def validate(self) -> None:
        get_family(self.family).check_size(self.joints, "joints")
        options.steps(self.total_steps, "total_steps")
        options.seed(self.seed)
        options.positive_int(self.eval_episodes, "eval_episodes")
        self.ppo.validate()

    def to_dict(self) -> dict:
        """The config as JSON; a field added after experts were cached (``LATER_FIELDS``) is left out at its default,
        so that those experts keep their keys."""
        return {k: v for k, v in dataclasses.asdict(self).items() if k not in LATER_FIELDS or v != LATER_FIELDS[k]}

    @classmethod
    def from_dict(cls, d: dict) -> "ExpertConfig":
        return cls(**{**d, "ppo": PPOConfig(**d["ppo"])})


class ExpertTrainer:
    """PPO on the true reward that keeps the policy scoring best on the selection targets (a trainer of
    ``runloop.train``); ``best.pt`` in the run folder holds that policy."""

    eval_columns = ("select_return",)

    def __init__(self, config: ExpertConfig, directory: Path):
        config.validate()
        self.config, self.directory = config, directory
        seeds = streams(config.seed, EXPERT_STREAMS)
        envs = get_family(config.family).make_batched(config.ppo.num_envs, config.joints)
        self.ppo = PPO(envs, config.ppo, seeds["policy"], config.total_steps, env_seed=seeds["envs"])
        self.best_return, self.best_step = -np.inf, 0

    @property
    def steps(self) -> int:
        return self.ppo.steps

    env_steps = steps

    def iterate(self) -> dict[str, float]:
        rollout = self.ppo.collect()
        stats = self.ppo.update(rollout, rollout.env_rewards)
        return {"step": self.ppo.steps, "train_return": rollout.mean_episode_return(), **stats}

    def evaluate(self) -> dict[str, float]:
        """Score the deterministic policy on the selection targets; keep it in best.pt if it is the best yet."""
        c = self.config
        score = evaluate(policy_fn(self.ppo.agent), c.joints, c.select_episodes, SELECT_SEED, c.family)
        if score.ret > self.best_return:
            self.best_return, self.best_step = score.ret, self.ppo.steps
            family = {} if c.family == "reacher" else {"family": c.family}  # a reacher's best.pt as it always was
            save_checkpoint(self.directory / "best.pt", {"agent": self.ppo.agent.state_dict(), "joints": c.joints,
                                                         "hidden": c.ppo.hidden, "step": self.ppo.steps, **family})
        return {"select_return": score.ret}

    def progress(self, row: dict[str, float]) -> dict[str, str]:
        return {"ret": f"{row['train_return']:.2f}", "best": f"{self.best_return:.2f}",
                "sps": f"{row['steps_per_s']:,.0f}"}

    def finish(self, directory: Path) -> tuple[dict, list[str]]:
        """The best policy scored on the held-out evaluation episodes."""
        c = self.config
        score = evaluate(policy_fn(load_expert(directory)), c.joints, c.eval_episodes, family=c.family)
        family = {} if c.family == "reacher" else {"family": c.family}
        return ({"joints": c.joints, **family, "seed": c.seed, "best_step": self.best_step,
                 "select_return": self.best_return, **{f"eval_{k}": v for k, v in score.to_dict().items()}},
                ["best.pt"])

    def state_dict(self) -> dict:
        return {"ppo": self.ppo.state_dict(), "best_return": self.best_return, "best_step": self.best_step}

    def load_state_dict(self, state: dict) -> None:
        self.ppo.load_state_dict(state["ppo"])
        self.best_return, self.best_step = float(state["best_return"]), int(state["best_step"])


def train_expert(config: ExpertConfig, directory: str | Path, progress: bool = True) -> dict:
    """Train (or resume) an expert in ``directory``; returns its final.json content."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    trainer = ExpertTrainer(config, directory)
    return train(trainer, directory, Schedule(config.total_steps, config.select_every, config.checkpoint_interval),
                 trainer.finish, f"expert {config.joints} {get_family(config.family).unit} seed {config.seed}"
                 + ("" if config.family == "reacher" else f" ({config.family})"), progress)


def load_expert_body(out: str | Path) -> tuple[Agent, str, int]:
    """The best policy of an expert run directory, its task family and its body's size."""
    path = Path(out) / "best.pt"
    state = load_checkpoint(path)
    try:
        family, size = state.get("family", "reacher"), int(state["joints"])
        layout = get_family(family).make_layout(size)
        agent = Agent(layout.dim, layout.num_joints, int(state["hidden"]))
        agent.load_state_dict(state["agent"])
    except (KeyError, RuntimeError, ValueError) as err:
        raise CorruptFileError(f"expert checkpoint {path} does not hold a policy: {err}") from None
    return agent, family, size


def load_expert(out: str | Path) -> Agent:
    """The best policy of an expert run directory."""
    return load_expert_body(out)[0]


def make_demos(expert_dir: str | Path, out: str | Path, episodes: int = DEMO_EPISODES, seed: int = DEMO_SEED) -> dict:
    """Roll the expert's deterministic policy out ``episodes`` times: the paper's D_SE (100 trajectories).

    Writes ``demos.npz`` (obs, next_obs, actions, rewards, episode_end; each (E, T, ...)) and the
    sidecar ``demos.json`` (joints: the body's size, seed, the arrays' sha256, expert checkpoint hash, mean return,
    version, layout; and the family, for a family other than the reacher).
    """
    options.positive_int(episodes, "episodes", 100_000)
    expert_dir, out = Path(expert_dir), Path(out)
    agent, family, size = load_expert_body(expert_dir)
    task = get_family(family)
    layout = task.make_layout(size)
    envs = task.make_batched(episodes, size)
    o, _ = envs.reset(seed=seed)
    T = task.episode_steps
    obs = np.zeros((T, episodes, layout.dim), np.float32)
    next_obs, actions = np.zeros_like(obs), np.zeros((T, episodes, layout.num_joints), np.float32)
    rewards, ends = np.zeros((T, episodes)), np.zeros((T, episodes), bool)
    for t in range(T):
        obs[t] = o
        actions[t] = clip_actions(agent.act(o, deterministic=True))
        o, rewards[t], _, ends[t], info = envs.step(actions[t])
        next_obs[t] = np.where(ends[t][:, None], info["final_obs"], o) if ends[t].any() else o
    swap = lambda a: np.ascontiguousarray(np.swapaxes(a, 0, 1))  # noqa: E731  (T, E) → (E, T)
    out.mkdir(parents=True, exist_ok=True)
    arrays = {"obs": swap(obs), "next_obs": swap(next_obs), "actions": swap(actions), "rewards": swap(rewards),
              "episode_end": swap(ends)}
    save_npz(out / "demos.npz", **arrays)
    meta = {"joints": size, **({} if family == "reacher" else {"family": family}), "episodes": episodes,
            "seed": seed, "mean_return": float(rewards.sum(0).mean()), "sha256": arrays_sha256(arrays),
            "expert_checkpoint_sha256": file_sha256(expert_dir / "best.pt"), "xdimlib": __version__,
            "layout": layout.to_dict()}
    write_json(out / "demos.json", meta)
    return meta


@dataclasses.dataclass(frozen=True)
class Demos:
    """Loaded demonstrations: arrays of shape (E, T, ...) and their sidecar."""

    obs: np.ndarray
    next_obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    episode_end: np.ndarray
    meta: dict

    @property
    def family(self) -> str:
        return self.meta.get("family", "reacher")

    @property
    def layout(self) -> Any:
        """The demonstrating body's layout (``shaping.Layout``)."""
        return get_family(self.family).make_layout(int(self.meta["joints"]))


def load_demos(directory: str | Path) -> Demos:
    """Load and validate ``demos.npz`` + ``demos.json``; any problem names the file."""
    directory = Path(directory)
    npz, sidecar = directory / "demos.npz", directory / "demos.json"
    meta = read_json(sidecar)
    try:
        family = get_family(meta.get("family", "reacher"), "its family")
        layout = family.make_layout(int(meta["joints"]))
        if meta["layout"] != layout.to_dict():
            raise ValueError(f"layout {meta['layout']} does not match a {meta['joints']}-{family.unit[:-1]} "
                             f"{family.name}")
    except (KeyError, TypeError, ValueError) as err:
        raise CorruptFileError(f"demo sidecar {sidecar} is invalid: {err}") from None
    arrays = load_npz(npz)
    need = {"obs": 3, "next_obs": 3, "actions": 3, "rewards": 2, "episode_end": 2}
    missing = sorted(set(need) - set(arrays))
    if missing:
        raise CorruptFileError(f"demo file {npz} lacks arrays {missing}")
    E, T = arrays["rewards"].shape[:2] if arrays["rewards"].ndim == 2 else (None, None)
    expected = {"obs": (E, T, layout.dim), "next_obs": (E, T, layout.dim), "actions": (E, T, layout.num_joints),
                "rewards": (E, T), "episode_end": (E, T)}
    for key, shape in expected.items():
        if arrays[key].shape != shape:
            raise CorruptFileError(f"demo file {npz}: {key} has shape {arrays[key].shape}, expected {shape} "
                                   f"for the {meta['joints']}-{family.unit[:-1]} layout in {sidecar.name}")
        if arrays[key].dtype.kind == "f" and not np.all(np.isfinite(arrays[key])):
            raise CorruptFileError(f"demo file {npz}: {key} holds non-finite values")
    if arrays_sha256({k: arrays[k] for k in expected}) != meta.get("sha256"):
        raise CorruptFileError(f"demo file {npz} does not hold the arrays whose sha256 {sidecar.name} records")
    return Demos(**{k: arrays[k] for k in expected}, meta=meta)
