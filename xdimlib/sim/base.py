"""What the envs of every task family share: the single env's keywords, rendering and closing
(:class:`MujocoEnv`), and the batched env (:class:`BatchedMujocoEnv`).

The batched env keeps the state of all K copies in one (K, nstate) array (MuJoCo's FULLPHYSICS state) and advances
it by one ``mujoco.rollout`` call per step; a family says how an episode starts, what is observed and what a step
earns (its hooks), and everything else is here: seeding, autoreset, truncation, checkpointable state and the refusal
of non-finite actions.
"""

from __future__ import annotations

import json
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import mujoco.rollout
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv


def nonfinite_action_error(actions: np.ndarray, batched: bool) -> ValueError:
    """The error for an action holding NaN or ±inf: which of them, the first such entry and how many more.

    Called only once the cheap ``np.isfinite(actions).all()`` has failed. ``actions`` is (K, N) when
    ``batched``, else (N,). Envs are numbered from 0 (as the info arrays are), joints from 1 (as in
    StateLayout).
    """
    kinds = [name for name, test in (("nan", np.isnan), ("inf", np.isposinf), ("-inf", np.isneginf))
             if test(actions).any()]
    where = np.argwhere(~np.isfinite(actions if batched else actions.reshape(1, -1)))
    env, joint = where[0]
    at = f"env {env}, joint {joint + 1}" if batched else f"joint {joint + 1}"
    more = f" and {len(where) - 1} more entries" if len(where) > 1 else ""
    return ValueError(f"action contains non-finite values ({', '.join(kinds)}) at {at}{more}")


def check_count(value: object, name: str, low: int, high: int) -> int:
    """A body's size (joints, links) as an int in low..high, or one ValueError naming ``name``."""
    if not isinstance(value, (int, np.integer)) or not low <= value <= high:
        raise ValueError(f"{name} must be an integer in {low}..{high}, got {value!r}")
    return int(value)


class MujocoEnv(gym.Env):
    """One body of a family: the keywords ``gym.make`` passes checked, ``render_mode`` None or 'rgb_array' (frames of
    ``width`` × ``height`` from the model's camera ``camera``), and closing the renderer."""

    env_id: ClassVar[str]
    """The registered id (named when ``gym.make`` passes a keyword the env does not take)."""
    keywords: ClassVar[str]
    """The env's keywords, as the error for an unknown one lists them."""
    camera: ClassVar[str]

    model: mujoco.MjModel
    data: mujoco.MjData
    """The family's model and its data, set by the family's ``__init__`` after this one's checks."""

    def __init__(self, render_mode: str | None, width: int, height: int, unknown: dict[str, object]):
        if unknown:  # gym.make passes its keywords through: name the ones this env takes
            raise TypeError(f"{self.env_id} takes no keyword {', '.join(map(repr, unknown))}; its keywords are "
                            f"{self.keywords}, render_mode (None or 'rgb_array'), width, height")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self._size = (width, height)
        self._renderer: mujoco.Renderer | None = None

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, height=self._size[1], width=self._size[0])
        mujoco.mj_forward(self.model, self.data)
        self._renderer.update_scene(self.data, camera=self.camera)
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class BatchedMujocoEnv(VectorEnv):
    """K copies of ``model`` (``vectorization_mode="vector_entry_point"``), ``frame_skip`` physics steps per env step.

    One ``mujoco.rollout`` call per step (``num_threads`` physics threads; 1 by default so that parallel runs of a
    sweep do not compete); observations and rewards are computed in numpy. Env i is seeded with ``seed + i``, so its
    transitions equal the single env's after ``reset(seed=seed + i)``. Episodes are truncated after
    ``max_episode_steps``. Autoreset is same-step by default (a truncated env's last observation is in
    ``info["final_obs"]``, the returned one starts the next episode); ``autoreset_mode="NextStep"`` gives
    gymnasium's next-step mode, which its vector wrappers need (the step after a truncation resets that env,
    ignores its action and earns nothing). ``step`` refuses actions holding NaN or ±inf (ValueError naming the env
    and joint) before any state changes.

    A family implements :meth:`_seed`, :meth:`_generators`, :meth:`_initial_state`, :meth:`_observe`,
    :meth:`_reset_info` and :meth:`_transition`.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}
    single_env: ClassVar[str]
    """The single env that renders (named when rendering is asked of the batched one)."""
    progress: ClassVar[str]
    """The ``info`` key a learner's rollout records each step: how far the task has come."""

    def __init__(self, model: mujoco.MjModel, single_spaces: tuple[spaces.Box, spaces.Box], frame_skip: int,
                 num_envs: int, num_threads: int, render_mode: str | None, max_episode_steps: int,
                 autoreset_mode: AutoresetMode | str):
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if not isinstance(max_episode_steps, (int, np.integer)) or max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be a positive integer, got {max_episode_steps!r}")
        modes = (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP)
        if AutoresetMode(autoreset_mode) not in modes:
            raise ValueError(f"autoreset_mode must be one of {', '.join(m.value for m in modes)}, got {autoreset_mode!r}")
        if render_mode is not None:
            raise ValueError(f"{type(self).__name__} does not render; use {self.single_env}(render_mode='rgb_array')")
        if not isinstance(num_threads, (int, np.integer)) or num_threads < 1:
            raise ValueError(f"num_threads must be a positive integer, got {num_threads!r}")
        self.metadata = {**self.metadata, "autoreset_mode": AutoresetMode(autoreset_mode)}
        self._next_step = self.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
        self.max_episode_steps = int(max_episode_steps)
        self.num_envs = int(num_envs)
        self.num_threads = int(num_threads)
        self.model = model
        self._frame_skip = frame_skip
        self._data = mujoco.MjData(self.model)
        self._models = [self.model] * self.num_envs
        self._datas = [self._data] + [mujoco.MjData(self.model) for _ in range(self.num_threads - 1)]
        # nthread=0: the calling thread steps all K copies; more threads split them in chunks.
        self._rollout = mujoco.rollout.Rollout(nthread=0 if self.num_threads == 1 else self.num_threads)
        self.single_observation_space, self.single_action_space = single_spaces
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.num_envs, *single_spaces[0].shape), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (self.num_envs, *single_spaces[1].shape), np.float32)
        self._spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        nq, nstate = self.model.nq, mujoco.mj_stateSize(self.model, self._spec)
        self._qpos = slice(1, 1 + nq)  # FULLPHYSICS state: [time, qpos, qvel, act, ...]
        self._qvel = slice(1 + nq, 1 + nq + self.model.nv)
        self._state = np.zeros((self.num_envs, nstate))
        self._out = np.zeros((self.num_envs, frame_skip, nstate))
        self._sensor = np.zeros((self.num_envs, frame_skip, 0))
        self._ctrl = np.zeros((self.num_envs, frame_skip, self.model.nu))
        self._t = np.zeros(self.num_envs, dtype=np.int64)
        self._pending = np.zeros(self.num_envs, dtype=bool)
        """Next-step autoreset: the envs whose episode ended on the last step (reset by the next one)."""
        self._seed(None)
        mujoco.mj_resetData(self.model, self._data)
        mujoco.mj_getState(self.model, self._data, self._state[0], self._spec)
        self._state[:] = self._state[0]

    # --- what a family says ---

    def _seed(self, seeds: list[int] | None) -> None:
        """Make env i's random generators from ``seeds[i]`` (unseeded ones for None)."""
        raise NotImplementedError

    def _generators(self) -> list[np.random.Generator]:
        """Every random generator, in the order checkpoints store them."""
        raise NotImplementedError

    def _initial_state(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(qpos, qvel) of env i's next episode, from its generators."""
        raise NotImplementedError

    def _observe(self, envs: np.ndarray | slice = slice(None)) -> np.ndarray:
        """The observations of the envs ``envs`` (a mask or a slice), from ``self._state``."""
        raise NotImplementedError

    def _reset_info(self) -> dict[str, np.ndarray]:
        """``reset``'s info, one array per key."""
        raise NotImplementedError

    def _before_step(self) -> Any:
        """What :meth:`_transition` needs of the state before the step (nothing by default)."""
        return None

    def _transition(self, before: Any, actions: np.ndarray,
                    pending: np.ndarray | tuple) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
        """(observations, rewards, info) after a step from ``before`` (:meth:`_before_step`) with ``actions``; the
        ``pending`` envs (next-step autoreset) have just been reset and earn nothing."""
        raise NotImplementedError

    # --- the rest is common ---

    def _reset_env(self, i: int) -> None:
        qpos, qvel = self._initial_state(i)
        self._state[i, 0] = 0.0
        self._state[i, self._qpos] = qpos
        self._state[i, self._qvel] = qvel
        self._t[i] = 0

    def get_state(self) -> dict[str, Any]:
        """The bodies' physics state, step counters and RNG states (for checkpoints)."""
        return {"state": self._state.copy(), "t": self._t.copy(), "pending": self._pending.copy(),
                "rngs": json.dumps([r.bit_generator.state for r in self._generators()])}

    def set_state(self, state: dict[str, Any]) -> None:
        if state["state"].shape != self._state.shape:
            raise ValueError(f"env state has shape {state['state'].shape}, expected {self._state.shape}")
        self._state[:], self._t[:] = state["state"], state["t"]
        self._pending[:] = state.get("pending", False)  # same-step checkpoints written before it existed lack it
        for rng, s in zip(self._generators(), json.loads(state["rngs"]), strict=True):
            rng.bit_generator.state = s

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, (int, np.integer)) else list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed list has {len(seeds)} entries, expected num_envs={self.num_envs}")
            self._seed(seeds)
        for i in range(self.num_envs):
            self._reset_env(i)
        self._pending[:] = False
        return self._observe(), self._reset_info()

    def step(self, actions):
        actions = np.asarray(actions, dtype=np.float64).reshape(self.action_space.shape)
        if not np.isfinite(actions).all():  # one check of the whole batch; the details only on failure
            raise nonfinite_action_error(actions, batched=True)
        before = self._before_step()
        self._ctrl[:] = actions[:, None, :]
        self._rollout.rollout(self._models, self._datas, self._state, self._ctrl, nstep=self._frame_skip,
                              control_spec=mujoco.mjtState.mjSTATE_CTRL.value, skip_checks=True,
                              state=self._out, sensordata=self._sensor)
        self._state[:] = self._out[:, -1]
        self._t += 1
        # next-step autoreset only: the envs whose episode ended last step start their next one instead
        pending = np.flatnonzero(self._pending) if self._next_step else ()
        for i in pending:
            self._reset_env(i)
        obs, rewards, info = self._transition(before, actions, pending)
        truncated = self._t >= self.max_episode_steps
        if self._next_step:
            self._pending[:] = truncated
        elif truncated.any():
            info["final_obs"], info["_final_obs"] = obs.copy(), truncated.copy()
            for i in np.flatnonzero(truncated):
                self._reset_env(i)
            obs[truncated] = self._observe(truncated)
        return obs, rewards, np.zeros(self.num_envs, bool), truncated, info
