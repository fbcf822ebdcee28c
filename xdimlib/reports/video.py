"""Videos of learned policies and the paper's Fig. 1 (the source expert beside the target agent), from cached
runs only: an expert's ``best.pt``, an imitation run's ``final.pt`` (``runs.stored_policy``).

Frames come from the family's single env with ``render_mode="rgb_array"`` (set ``MUJOCO_GL=egl`` on a headless machine);
MP4 files are written by imageio's ffmpeg plugin (``imageio-ffmpeg`` ships its own ffmpeg binary).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..core.provenance import header
from ..learn.evaluate import EVAL_SEED
from ..learn.ppo import policy_fn
from ..pipeline.runs import imitation_policies, run_family, stored_policy
from ..sim.envs import clip_actions
from ..sim.families import get_family

FPS = 25
"""Frames per second of the videos (the reacher steps 50 times per simulated second: half speed; ``SPEED_UP``)."""


def episode_frames(policy: Callable[[np.ndarray], np.ndarray], joints: int, seed: int, size: int = 240,
                   family: str = "reacher", every: int = 1) -> np.ndarray:
    """Frames (size, size, 3) of one deterministic episode of the ``family``'s body of size ``joints`` on env seed
    ``seed`` (for reachers, the same target for every body: ``envs.TARGET_STREAM``): the start and every ``every``-th
    step's, T // every + 1 of them (a swimmer's frame takes about ten times a reacher's to render)."""
    task = get_family(family)
    env = task.make_single(joints, render_mode="rgb_array", width=size, height=size)
    try:
        obs, _ = env.reset(seed=seed)
        frames = [env.render()]
        for t in range(1, task.episode_steps + 1):
            obs, *_ = env.step(clip_actions(np.asarray(policy(obs[None]), dtype=np.float64))[0])
            if t % every == 0:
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


SPEED_UP = {"reacher": 1, "swimmer": 5}
"""Each family's video shows every this many steps' frame: the reacher's at half speed, the swimmer's 1000-step
episode at five times (8 s)."""


def render(folder: str | Path, path: str | Path, episodes: int = 1, seed: int = EVAL_SEED) -> Path:
    """A video (MP4 or GIF, by ``path``'s suffix) of the policy a cached run folder holds, on ``episodes``
    held-out episodes one after the other."""
    agent, joints, _ = stored_policy(folder)
    family = run_family(folder)
    return write_video(np.concatenate([episode_frames(policy_fn(agent), joints, seed + k, family=family,
                                                      every=SPEED_UP[family]) for k in range(episodes)]), path)


def fig1(run: str | Path, out_dir: str | Path, caption: str, seed: int = EVAL_SEED,
         times: tuple[int, ...] = (0, 5, 10, 20, 50), name: str = "fig1_imitation") -> list[Path]:
    """Fig. 1 of a finished imitation run: its source expert (top) and its target agent (bottom) on one
    held-out episode (env seed ``seed``), frames at ``times``; ``name``.png/pdf in ``out_dir`` (``caption``: what
    generated it). A swimmer run's filmstrip is the same figure (its camera follows the front)."""
    from ..imitation.methods import method_label
    from .plots import plt, save_figure

    expert, ta, config = imitation_policies(run)
    expert_joints, agent_joints = config["expert_joints"], config["agent_joints"]
    family = config.get("family", "reacher")
    unit = get_family(family).unit
    every = max(1, int(np.gcd.reduce(times)))  # render only the frames at that stride, the figure's among them
    rows = [(f"source expert, {expert_joints} {unit}",
             episode_frames(policy_fn(expert), expert_joints, seed, family=family, every=every)),
            (f"target agent, {agent_joints} {unit}",
             episode_frames(policy_fn(ta), agent_joints, seed, family=family, every=every))]
    fig, axes = plt.subplots(2, len(times), figsize=(2.2 * len(times), 4.8))
    for row, (label, frames) in zip(axes, rows):
        for ax, t in zip(row, times):
            ax.imshow(frames[t // every])
            ax.set_xticks([]), ax.set_yticks([])
            ax.set_title(f"t = {t}", fontsize=8)
        row[0].set_ylabel(label, fontsize=9)
    fig.suptitle(f"The {agent_joints}-{unit[:-1]} target agent imitates the {expert_joints}-{unit[:-1]} source expert: "
                 f"{method_label(config['method'], config['negatives'] != 'sa')}, seed {config['seed']}", fontsize=10)
    fig.tight_layout(h_pad=1.5)
    return save_figure(fig, out_dir, name, f"{caption}, {header(short=True)}; held-out episode (env seed {seed})")
