"""The planar N-link swimmer, the locomotion task family, built in code with ``mujoco.MjSpec``.

It generalises gymnasium's ``Swimmer-v5`` to ``num_links`` from 3 to 6: N equal capsules chained by N − 1
actuated hinges, in a viscous fluid. The front link (the torso) carries two slide joints (x, y) and a free
hinge (its orientation). Every physical constant is Swimmer-v5's; for ``num_links=3`` the compiled model is
gymnasium's, and so are the trajectories (tests/test_swimmer.py compares both).

Observation, Swimmer-v5's default generalised, ``2N + 2`` dims (qpos without the front's x and y, then qvel)::

    [θ0, θ1..θ_{N-1}, ẋ0, ẏ0, θ̇0, θ̇1..θ̇_{N-1}]

θ0 is the front's orientation, θj the angle of hinge j (between link j − 1 and link j), (x0, y0) the front's
origin (where its slide joints act: 0.5 behind its rear end, at the middle of link 1 when straight).

Reward (Swimmer-v5's): ``FORWARD_REWARD_WEIGHT · ẋ0 − CTRL_COST_WEIGHT · Σ a²`` per step, ẋ0 the front's x
displacement over the step divided by its duration ``DT``. Swimmer-v5 never terminates; episodes are truncated
after ``EPISODE_STEPS``.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import gymnasium as gym
import mujoco
import mujoco.rollout
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from .envs import nonfinite_action_error

MIN_LINKS, MAX_LINKS = 3, 6
LINK_LENGTH = 1.0
"""Every link's length (gymnasium's capsules, each 1 long)."""
LINK_RADIUS = 0.1
LINK_DENSITY = 1000.0
"""kg/m³ of the links: each capsule weighs 35.6 kg, so the centre of mass is the mean of the link centres."""
FRONT_OFFSET = 0.5
"""The front link spans FRONT_OFFSET..FRONT_OFFSET + LINK_LENGTH ahead of its origin, where hinge 1 also sits."""
FLUID_DENSITY = 4000.0
FLUID_VISCOSITY = 0.1
TIMESTEP = 0.01
FRAME_SKIP = 4
DT = TIMESTEP * FRAME_SKIP
"""Seconds per env step (Swimmer-v5's ``dt``)."""
ARMATURE = 0.1
"""Armature of every joint, the slides included (Swimmer-v5's joint default)."""
HINGE_RANGE = 100.0
"""Each actuated hinge is limited to ±HINGE_RANGE degrees."""
GEAR = 150.0
EPISODE_STEPS = 1000
FORWARD_REWARD_WEIGHT = 1.0
CTRL_COST_WEIGHT = 1e-4
RESET_NOISE_SCALE = 0.1
"""Every qpos and qvel entry starts uniform in ±RESET_NOISE_SCALE (qpos, then qvel, from the env's RNG)."""


def check_num_links(num_links: int, name: str = "num_links") -> int:
    if not isinstance(num_links, (int, np.integer)) or not MIN_LINKS <= num_links <= MAX_LINKS:
        raise ValueError(f"{name} must be an integer in {MIN_LINKS}..{MAX_LINKS}, got {num_links!r}")
    return int(num_links)


@dataclasses.dataclass(frozen=True)
class SwimmerLayout:
    """Which observation indices belong to which hinge, and which are common to every body.

    Hinges are numbered 1..N − 1 (gymnasium's ``motor1_rot``, ...); index 0 is the front. The common dims are the
    front's state, the same quantities in every body: its orientation θ0, its origin's velocity (ẋ0, ẏ0) and its
    angular velocity θ̇0. The task variable z_task of locomotion, the centre of mass's velocity, is not an
    observation dim: :func:`com_velocity` computes it from the observation (it needs only angles and velocities).
    """

    num_links: int

    def __post_init__(self) -> None:
        check_num_links(self.num_links)

    GROUPS = ("angle", "vel")
    """The per-hinge groups, in observation order."""
    COMMON = ("θ0", "ẋ0", "ẏ0", "θ̇0")
    """The front's dims (s_common), in observation order."""

    @property
    def num_joints(self) -> int:
        """The actuated hinges (the action's size)."""
        return self.num_links - 1

    @property
    def dim(self) -> int:
        return 2 * self.num_joints + len(self.COMMON)

    @property
    def angles(self) -> np.ndarray:
        """Indices of θ0..θ_{N-1}, the front's orientation and the hinge angles (qpos without x0, y0)."""
        return np.arange(self.num_links)

    @property
    def velocities(self) -> np.ndarray:
        """Indices of ẋ0, ẏ0, θ̇0..θ̇_{N-1} (qvel)."""
        return np.arange(self.num_links, self.dim)

    def group(self, name: str) -> np.ndarray:
        """Indices of one per-hinge group ('angle' or 'vel'), hinges 1..N − 1 in order."""
        return {"angle": self.angles[1:], "vel": self.velocities[3:]}[name]

    def joint(self, j: int) -> np.ndarray:
        """Indices [θj, θ̇j] of hinge j (1-based)."""
        if not 1 <= j <= self.num_joints:
            raise ValueError(f"joint must be in 1..{self.num_joints}, got {j!r}")
        return np.array([self.angles[j], self.velocities[2 + j]])

    @property
    def joint_dims(self) -> np.ndarray:
        return np.concatenate([self.group(g) for g in self.GROUPS])

    @property
    def common(self) -> np.ndarray:
        return np.array([self.angles[0], *self.velocities[:3]])

    @property
    def names(self) -> list[str]:
        """Every dim's name, in observation order, e.g. 'θ0', 'θ2', 'ẋ0', 'θ̇1'."""
        n = range(1, self.num_links)
        return ["θ0", *(f"θ{j}" for j in n), "ẋ0", "ẏ0", "θ̇0", *(f"θ̇{j}" for j in n)]

    def to_dict(self) -> dict[str, Any]:
        return {"num_links": self.num_links, "dim": self.dim, "names": self.names}


def build_swimmer_spec(num_links: int) -> mujoco.MjSpec:
    """The swimmer as an ``MjSpec``: a loop over links, gymnasium Swimmer-v5's parameters.

    Only the looks differ from gymnasium's ``swimmer.xml``: plain colours and a checker floor instead of its
    textured materials and skybox.
    """
    n = check_num_links(num_links)
    spec = mujoco.MjSpec()
    spec.modelname = f"swimmer{n}"
    spec.compiler.degree = True  # hinge ranges in degrees, as swimmer.xml: the same radians, bit for bit
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.density = FLUID_DENSITY
    spec.option.viscosity = FLUID_VISCOSITY
    spec.default.joint.armature = ARMATURE
    spec.default.geom.contype = 0
    spec.default.geom.conaffinity = 0
    spec.default.geom.condim = 1
    spec.default.geom.rgba = [0.8, 0.6, 0.4, 1]

    spec.add_texture(name="checker", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     width=100, height=100, rgb1=[0, 0, 0], rgb2=[0.8, 0.8, 0.8])
    floor = spec.add_material(name="floor", texrepeat=[30, 30], reflectance=0.5, shininess=1, specular=1)
    floor.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "checker"
    world = spec.worldbody
    world.add_light(type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=[0, 0, 1.3], dir=[0, 0, -1],
                    diffuse=[1, 1, 1], specular=[0.1, 0.1, 0.1])
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, pos=[0, 0, -0.1], size=[40, 40, 0.1], condim=3,
                   material="floor", rgba=[0.8, 0.9, 0.8, 1])

    torso = world.add_body(name="torso")
    camera = torso.add_camera(name="track", mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM, pos=[0, -3, 3])
    camera.alt.type, camera.alt.xyaxes = mujoco.mjtOrientation.mjORIENTATION_XYAXES, [1, 0, 0, 0, 1, 1]
    torso.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[LINK_RADIUS, 0, 0], density=LINK_DENSITY,
                   fromto=[FRONT_OFFSET + LINK_LENGTH, 0, 0, FRONT_OFFSET, 0, 0])
    for name, axis in (("slider1", [1, 0, 0]), ("slider2", [0, 1, 0])):
        torso.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis)
    torso.add_joint(name="free_body_rot", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1])

    parent, pos = torso, [FRONT_OFFSET, 0, 0]
    for j in range(1, n):
        body = parent.add_body(name=f"link{j}", pos=pos)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[LINK_RADIUS, 0, 0], density=LINK_DENSITY,
                      fromto=[0, 0, 0, -LINK_LENGTH, 0, 0])
        body.add_joint(name=f"motor{j}_rot", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                       limited=mujoco.mjtLimited.mjLIMITED_TRUE, range=[-HINGE_RANGE, HINGE_RANGE])
        parent, pos = body, [-LINK_LENGTH, 0, 0]

    for j in range(1, n):
        spec.add_actuator(name=f"motor{j}", target=f"motor{j}_rot", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gear=[GEAR, 0, 0, 0, 0, 0], ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                          ctrlrange=[-1.0, 1.0])
    return spec


def sample_initial_state(rng: np.random.Generator, num_links: int) -> tuple[np.ndarray, np.ndarray]:
    """(qpos, qvel) of a fresh episode, drawn as Swimmer-v5 draws them: all U(±RESET_NOISE_SCALE), qpos first."""
    nq = num_links + 2
    qpos = rng.uniform(-RESET_NOISE_SCALE, RESET_NOISE_SCALE, size=nq)
    qvel = rng.uniform(-RESET_NOISE_SCALE, RESET_NOISE_SCALE, size=nq)
    return qpos, qvel


def observe(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """Observations, batched over leading dims: (..., N + 2), (..., N + 2) → (..., 2N + 2), float32."""
    return np.concatenate([qpos[..., 2:], qvel], axis=-1).astype(np.float32)


def com_weights(num_links: int) -> np.ndarray:
    """w with centre of mass = (x0, y0) + Σ_i w_i (cos φ_i, sin φ_i), φ_i = θ0 + … + θi the heading of link i.

    Link 0's centre is FRONT_OFFSET + L/2 ahead of the front's origin; link k ≥ 1's is FRONT_OFFSET ahead, then L
    back along links 1..k − 1, then L/2 back along link k. The links weigh the same, so the mean of the centres.
    """
    n = check_num_links(num_links)
    centres = np.zeros((n, n))
    centres[0, 0] = FRONT_OFFSET + LINK_LENGTH / 2
    for k in range(1, n):
        centres[k, 0] = FRONT_OFFSET
        centres[k, 1:k] = -LINK_LENGTH
        centres[k, k] = -LINK_LENGTH / 2
    return centres.mean(axis=0)


def com_velocity(obs: np.ndarray, num_links: int) -> np.ndarray:
    """z_task of locomotion: the centre of mass's (ẋ, ẏ), batched: (..., 2N + 2) observations → (..., 2).

    Not an observation dim, but a function of the observation (the heading and velocity terms of
    :func:`com_weights`' position, differentiated), so it can be computed from stored demonstrations.
    """
    layout = SwimmerLayout(num_links)
    phi = np.cumsum(obs[..., layout.angles], axis=-1)
    vel = obs[..., layout.velocities]
    omega = np.cumsum(vel[..., 2:], axis=-1)
    w = com_weights(num_links) * omega
    return vel[..., :2] + np.stack([-(w * np.sin(phi)).sum(-1), (w * np.cos(phi)).sum(-1)], axis=-1)


def position_info(xy: np.ndarray) -> dict[str, np.ndarray]:
    """Swimmer-v5's position keys of ``info``, batched: the front's origin (..., 2)."""
    return {"x_position": xy[..., 0], "y_position": xy[..., 1], "distance_from_origin": np.linalg.norm(xy, axis=-1)}


def step_terms(xy_before: np.ndarray, xy_after: np.ndarray,
               action: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Swimmer-v5's reward and step ``info``, batched: the front's origin (..., 2) before and after, actions (..., N − 1).

    reward = reward_forward + reward_ctrl, reward_forward = FORWARD_REWARD_WEIGHT · x_velocity and
    reward_ctrl = −CTRL_COST_WEIGHT · Σ a² (the action as given: MuJoCo clamps it to [-1, 1], the cost does not).
    """
    velocity = (xy_after - xy_before) / DT
    forward = FORWARD_REWARD_WEIGHT * velocity[..., 0]
    ctrl = -CTRL_COST_WEIGHT * np.square(action).sum(-1)
    info = {**position_info(xy_after), "x_velocity": velocity[..., 0], "y_velocity": velocity[..., 1],
            "reward_forward": forward, "reward_ctrl": ctrl}
    return forward + ctrl, info


def _spaces(num_links: int) -> tuple[spaces.Box, spaces.Box]:
    layout = SwimmerLayout(num_links)
    obs = spaces.Box(-np.inf, np.inf, shape=(layout.dim,), dtype=np.float32)
    act = spaces.Box(-1.0, 1.0, shape=(layout.num_joints,), dtype=np.float32)
    return obs, act


class SwimmerEnv(gym.Env):
    """One N-link swimmer; registered as ``xdimlib/Swimmer-v0``. As gymnasium's Swimmer-v5, it never terminates
    and ends its episodes through gymnasium's TimeLimit: ``gym.make`` truncates at 1000 steps (``EPISODE_STEPS``;
    ``max_episode_steps=N`` sets another limit), a bare ``SwimmerEnv`` never.

    Observations are float32 (Swimmer-v5's are float64), as the reacher's and what PPO stores. ``step`` refuses an
    action holding NaN or ±inf (ValueError naming the joint) before the state changes.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1 / DT)}

    def __init__(self, num_links: int = 3, render_mode: str | None = None, width: int = 480, height: int = 480,
                 **unknown: object):
        if unknown:  # gym.make passes its keywords through: name the ones this env takes
            raise TypeError(f"xdimlib/Swimmer-v0 takes no keyword {', '.join(map(repr, unknown))}; its keywords are "
                            f"num_links ({MIN_LINKS}..{MAX_LINKS}), render_mode (None or 'rgb_array'), width, height")
        self.num_links = check_num_links(num_links)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.layout = SwimmerLayout(self.num_links)
        self.model = build_swimmer_spec(self.num_links).compile()
        self.data = mujoco.MjData(self.model)
        self.observation_space, self.action_space = _spaces(self.num_links)
        self._size = (width, height)
        self._renderer: mujoco.Renderer | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:], self.data.qvel[:] = sample_initial_state(self.np_random, self.num_links)
        mujoco.mj_forward(self.model, self.data)
        return observe(self.data.qpos, self.data.qvel), position_info(self.data.qpos[:2].copy())

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if not np.isfinite(action).all():  # MuJoCo would only warn, and the rewards turn NaN
            raise nonfinite_action_error(action, batched=False)
        xy_before = self.data.qpos[:2].copy()
        self.data.ctrl[:] = action
        mujoco.mj_step(self.model, self.data, nstep=FRAME_SKIP)
        reward, info = step_terms(xy_before, self.data.qpos[:2].copy(), action)
        return observe(self.data.qpos, self.data.qvel), float(reward), False, False, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, height=self._size[1], width=self._size[0])
        mujoco.mj_forward(self.model, self.data)
        self._renderer.update_scene(self.data, camera="track")
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class BatchedSwimmerEnv(VectorEnv):
    """K swimmers stepped together in one process (``vectorization_mode="vector_entry_point"``), as
    :class:`~xdimlib.sim.envs.BatchedReacherEnv` steps reachers.

    The state of all K swimmers lives in one (K, nstate) array and is advanced by one ``mujoco.rollout`` call per
    step (``num_threads`` physics threads, 1 by default); observations, rewards and ``info`` (Swimmer-v5's keys, one
    array each) are computed in numpy. Env i is seeded with ``seed + i``, so its transitions equal
    ``SwimmerEnv().reset(seed=seed + i)``'s. Episodes are truncated after ``max_episode_steps`` (1000, as
    ``gym.make_vec`` passes the registered limit). Autoreset is same-step by default (a truncated env's last
    observation is in ``info["final_obs"]``, the returned one starts the next episode); ``autoreset_mode="NextStep"``
    gives gymnasium's next-step mode (the step after a truncation resets that env, ignores its action and returns
    reward 0 and zero velocities). ``step`` refuses actions holding NaN or ±inf (ValueError naming the env and joint)
    before any state changes.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 64, num_links: int = 3, num_threads: int = 1,
                 render_mode: str | None = None, max_episode_steps: int = EPISODE_STEPS,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP):
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if not isinstance(max_episode_steps, (int, np.integer)) or max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be a positive integer, got {max_episode_steps!r}")
        if not isinstance(num_threads, (int, np.integer)) or num_threads < 1:
            raise ValueError(f"num_threads must be a positive integer, got {num_threads!r}")
        modes = (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP)
        if AutoresetMode(autoreset_mode) not in modes:
            raise ValueError(f"autoreset_mode must be one of {', '.join(m.value for m in modes)}, got {autoreset_mode!r}")
        if render_mode is not None:
            raise ValueError("BatchedSwimmerEnv does not render; use SwimmerEnv(render_mode='rgb_array')")
        self.metadata = {**self.metadata, "autoreset_mode": AutoresetMode(autoreset_mode)}
        self._next_step = self.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
        self.max_episode_steps = int(max_episode_steps)
        self.num_envs = int(num_envs)
        self.num_links = check_num_links(num_links)
        self.num_threads = int(num_threads)
        self.layout = SwimmerLayout(self.num_links)
        self.model = build_swimmer_spec(self.num_links).compile()
        self._data = mujoco.MjData(self.model)
        self._models = [self.model] * self.num_envs
        self._datas = [self._data] + [mujoco.MjData(self.model) for _ in range(self.num_threads - 1)]
        # nthread=0: the calling thread steps all K swimmers; more threads split them in chunks.
        self._rollout = mujoco.rollout.Rollout(nthread=0 if self.num_threads == 1 else self.num_threads)
        self.single_observation_space, self.single_action_space = _spaces(self.num_links)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.num_envs, self.layout.dim), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (self.num_envs, self.layout.num_joints), np.float32)
        self._spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        nq, nstate = self.model.nq, mujoco.mj_stateSize(self.model, self._spec)
        self._qpos = slice(1, 1 + nq)  # FULLPHYSICS state: [time, qpos, qvel, act, ...]
        self._qvel = slice(1 + nq, 1 + nq + self.model.nv)
        self._xy = slice(1, 3)  # the front's origin: the slides, qpos[0:2]
        self._state = np.zeros((self.num_envs, nstate))
        self._out = np.zeros((self.num_envs, FRAME_SKIP, nstate))
        self._sensor = np.zeros((self.num_envs, FRAME_SKIP, 0))
        self._ctrl = np.zeros((self.num_envs, FRAME_SKIP, self.model.nu))
        self._t = np.zeros(self.num_envs, dtype=np.int64)
        self._pending = np.zeros(self.num_envs, dtype=bool)
        """Next-step autoreset: the envs whose episode ended on the last step (reset by the next one)."""
        self._rngs: list[np.random.Generator] = [np.random.default_rng() for _ in range(self.num_envs)]
        mujoco.mj_resetData(self.model, self._data)
        mujoco.mj_getState(self.model, self._data, self._state[0], self._spec)
        self._state[:] = self._state[0]

    def _reset_env(self, i: int) -> None:
        qpos, qvel = sample_initial_state(self._rngs[i], self.num_links)
        self._state[i, 0] = 0.0
        self._state[i, self._qpos] = qpos
        self._state[i, self._qvel] = qvel
        self._t[i] = 0

    def _observe(self, envs: np.ndarray | slice = slice(None)) -> np.ndarray:
        return observe(self._state[envs, self._qpos], self._state[envs, self._qvel])

    def get_state(self) -> dict[str, Any]:
        """The swimmers' physics state, step counters and RNG states (for checkpoints)."""
        return {"state": self._state.copy(), "t": self._t.copy(), "pending": self._pending.copy(),
                "rngs": json.dumps([r.bit_generator.state for r in self._rngs])}

    def set_state(self, state: dict[str, Any]) -> None:
        if state["state"].shape != self._state.shape:
            raise ValueError(f"env state has shape {state['state'].shape}, expected {self._state.shape}")
        self._state[:], self._t[:], self._pending[:] = state["state"], state["t"], state["pending"]
        for rng, s in zip(self._rngs, json.loads(state["rngs"]), strict=True):
            rng.bit_generator.state = s

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, (int, np.integer)) else list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed list has {len(seeds)} entries, expected num_envs={self.num_envs}")
            self._rngs = [np.random.default_rng(s) for s in seeds]
        for i in range(self.num_envs):
            self._reset_env(i)
        self._pending[:] = False
        return self._observe(), position_info(self._state[:, self._xy].copy())

    def step(self, actions):
        actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, self.layout.num_joints)
        if not np.isfinite(actions).all():  # one check of the whole batch; the details only on failure
            raise nonfinite_action_error(actions, batched=True)
        xy_before = self._state[:, self._xy].copy()
        self._ctrl[:] = actions[:, None, :]
        self._rollout.rollout(self._models, self._datas, self._state, self._ctrl, nstep=FRAME_SKIP,
                              control_spec=mujoco.mjtState.mjSTATE_CTRL.value, skip_checks=True,
                              state=self._out, sensordata=self._sensor)
        self._state[:] = self._out[:, -1]
        self._t += 1
        # next-step autoreset only: the envs whose episode ended last step start their next one instead
        pending = np.flatnonzero(self._pending) if self._next_step else ()
        for i in pending:
            self._reset_env(i)
        rewards, info = step_terms(xy_before, self._state[:, self._xy].copy(), actions)
        if len(pending):  # no transition: its "before" is the last episode's end
            for key in ("x_velocity", "y_velocity", "reward_forward", "reward_ctrl"):
                info[key][pending] = 0.0
            rewards[pending] = 0.0
        obs = self._observe()
        truncated = self._t >= self.max_episode_steps
        if self._next_step:
            self._pending[:] = truncated
        elif truncated.any():
            info["final_obs"], info["_final_obs"] = obs.copy(), truncated.copy()
            for i in np.flatnonzero(truncated):
                self._reset_env(i)
            obs[truncated] = self._observe(truncated)
        return obs, rewards, np.zeros(self.num_envs, bool), truncated, info
