"""Videos of learned policies and the paper's Fig. 1 (the source expert beside the target agent), from cached
runs only: an expert's ``best.pt``, an imitation run's ``final.pt`` (``runs.stored_policy``).

Frames come from ``ReacherEnv(render_mode="rgb_array")`` (set ``MUJOCO_GL=egl`` on a headless machine);
MP4 files are written by imageio's ffmpeg plugin (``imageio-ffmpeg`` ships its own ffmpeg binary).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..core.provenance import header
from ..learn.evaluate import EVAL_SEED
from ..learn.ppo import policy_fn
from ..pipeline.runs import imitation_policies, stored_policy
from ..sim.envs import EPISODE_STEPS, ReacherEnv, clip_actions

FPS = 25
"""Frames per second of the videos (the env steps at 50 per simulated second: half speed)."""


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
    from ..imitation.methods import method_label
    from .plots import plt, save_figure

    expert, ta, config = imitation_policies(run)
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
    return save_figure(fig, out_dir, "fig1_imitation", f"{caption}, {header(short=True)}; held-out target (env seed "
                                                       f"{seed})")
