"""Videos of learned policies and the paper's Fig. 1 (the source expert beside the target agent), from stored
runs only: an expert's ``best.pt``, an imitation run's ``final.pt``.

Frames come from ``ReacherEnv(render_mode="rgb_array")`` (set ``MUJOCO_GL=egl`` on a headless machine);
MP4 files are written by imageio's ffmpeg plugin (``imageio-ffmpeg`` ships its own ffmpeg binary).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from . import __version__
from .envs import EPISODE_STEPS, ReacherEnv, StateLayout, clip_actions
from .evaluate import EVAL_SEED
from .ppo import Agent, PPOConfig, policy_fn
from .storage import CorruptFileError, load_checkpoint, read_json

FPS = 25
"""Frames per second of the videos (the env steps at 50 per simulated second: half speed)."""


def load_imitation_policy(run: str | Path) -> tuple[Agent, dict]:
    """TA's final policy of an imitation run folder, and the run's config (config.json's ``ail``)."""
    run = Path(run)
    config = read_json(run / "config.json")["ail"]
    state = load_checkpoint(run / "final.pt")
    joints = int(config["agent_joints"])
    agent = Agent(StateLayout(joints).dim, joints, PPOConfig(**config["ppo"]).hidden)
    try:
        agent.load_state_dict(state["trainer"]["ta"]["agent"])
    except (KeyError, RuntimeError) as err:
        raise CorruptFileError(f"{run / 'final.pt'} does not hold TA's policy: {err}") from None
    return agent, config


def run_policies(run: str | Path) -> tuple[Agent, Agent, dict]:
    """A finished imitation run's source expert (the one its demonstrations came from), TA's final policy, and
    the run's config."""
    from .experts import load_expert
    from .runs import expert_config, expert_dir

    run = Path(run)
    if not (run / "final.json").exists():
        raise FileNotFoundError(f"{run} is not a finished imitation run (no final.json)")
    ta, config = load_imitation_policy(run)
    budget = read_json(run / "final.json")["budget"]
    expert = load_expert(expert_dir(expert_config(config["expert_joints"], 0, budget), run.parent.parent))
    return expert, ta, config


def episode_frames(policy: Callable[[np.ndarray], np.ndarray], joints: int, seed: int, size: int = 240) -> np.ndarray:
    """(T + 1, size, size, 3) frames of one deterministic episode on env seed ``seed`` (the same target for
    every body: ``envs.TARGET_STREAM``)."""
    env = ReacherEnv(joints, render_mode="rgb_array", width=size, height=size)
    try:
        obs, _ = env.reset(seed=seed)
        frames = [env.render()]
        for _ in range(EPISODE_STEPS):
            obs, *_ = env.step(clip_actions(np.asarray(policy(obs[None]), dtype=np.float64))[0])
            frames.append(env.render())
        return np.stack(frames)
    finally:
        env.close()


def write_video(frames: np.ndarray, path: str | Path, fps: int = FPS) -> Path:
    """Frames (T, H, W, 3) as an H.264 MP4 (``.mp4``) or an animated GIF (``.gif``)."""
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".gif":
        imageio.mimwrite(path, list(frames), duration=1000 / fps, loop=0)
    else:
        imageio.mimwrite(path, list(frames), fps=fps, codec="libx264", macro_block_size=8)
    return path


def stored_policy(folder: str | Path) -> tuple[Agent, int, str]:
    """The policy a cached run folder holds: an expert's best (``best.pt``) or an imitation run's TA (``final.pt``);
    with its number of joints and what it is ('expert' or 'ta')."""
    from .experts import load_expert

    folder = Path(folder)
    if (folder / "best.pt").exists() and (folder / "final.json").exists():
        agent = load_expert(folder)
        return agent, agent.log_std.shape[0], "expert"
    if (folder / "final.pt").exists() and (folder / "final.json").exists():
        agent, config = load_imitation_policy(folder)
        return agent, int(config["agent_joints"]), "ta"
    raise FileNotFoundError(f"{folder} is neither a finished expert (best.pt) nor a finished imitation run (final.pt)")


def render(folder: str | Path, path: str | Path, episodes: int = 1, seed: int = EVAL_SEED) -> Path:
    """A video (MP4 or GIF, by ``path``'s suffix) of the policy a cached run folder holds, on ``episodes``
    held-out targets one after the other."""
    agent, joints, _ = stored_policy(folder)
    return write_video(np.concatenate([episode_frames(policy_fn(agent), joints, seed + k) for k in range(episodes)]),
                       path)


def fig1(run: str | Path, out_dir: str | Path, caption: str, seed: int = EVAL_SEED,
         times: tuple[int, ...] = (0, 5, 10, 20, 50)) -> list[Path]:
    """Fig. 1 of a finished imitation run: its source expert (top) and its target agent (bottom) on one
    held-out target (env seed ``seed``), frames at ``times``; ``fig1_imitation.png/pdf`` in ``out_dir``
    (``caption``: what generated it)."""
    from .methods import method_label
    from .plots import plt, save_figure

    expert, ta, config = run_policies(run)
    expert_joints, agent_joints = config["expert_joints"], config["agent_joints"]
    rows = [(f"source expert, {expert_joints} joints", episode_frames(policy_fn(expert), expert_joints, seed)),
            (f"target agent, {agent_joints} joints", episode_frames(policy_fn(ta), agent_joints, seed))]
    fig, axes = plt.subplots(2, len(times), figsize=(2.2 * len(times), 4.8))
    for row, (label, frames) in zip(axes, rows):
        for ax, t in zip(row, times):
            ax.imshow(frames[t])
            ax.set_xticks([]), ax.set_yticks([])
            ax.set_title(f"t = {t}", fontsize=8)
        row[0].set_ylabel(label, fontsize=9)
    fig.suptitle(f"The {agent_joints}-joint target agent imitates the {expert_joints}-joint source expert: "
                 f"{method_label(config['method'], config['negatives'] != 'sa')}, seed {config['seed']}", fontsize=10)
    fig.tight_layout(h_pad=1.5)
    return save_figure(fig, out_dir, "fig1_imitation", f"{caption}, xdimlib {__version__}; held-out target (env seed "
                                                       f"{seed})")
