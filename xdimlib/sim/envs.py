"""The N-joint planar reacher (paper section VI.A), built in code with ``mujoco.MjSpec``.

It generalises gymnasium's ``Reacher-v5`` to ``num_joints`` from 2 to 6 with the same total
reach (0.2 arm + 0.01 fingertip), so every body can reach every target. For ``num_joints=2``
the model is gymnasium's (tests/test_envs.py compares trajectories).

Observation (paper eq. (12)/(13)), ``3N + 6`` dims::

    [cos θ1..θN, sin θ1..θN, θ̇1..θ̇N, x_f, y_f, z_f, x_t, y_t, z_t]

Reward (gymnasium's Reacher): ``-‖fingertip − target‖₂ − Σ a²`` per step. The paper writes a
squared distance, but its Expert (−4.29) and Random (−43.8) rows are on the scale of this
reward on a 2-joint body, so we use gymnasium's. The fingertip is taken from the state *after*
the step (gymnasium reads MuJoCo's body positions, which lag one physics substep behind).
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import gymnasium as gym
import mujoco
import mujoco.rollout
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

MIN_JOINTS, MAX_JOINTS = 2, 6
ARM_LENGTH = 0.2
"""Total link length; link i is ARM_LENGTH / N long (gymnasium's 0.1 + 0.1 for N = 2)."""
FINGERTIP_OFFSET = 0.01
"""The fingertip sits this far past the end of the last link."""
ARM_HEIGHT = 0.01
"""z of the arm and the target (the constant z_f, z_t of eq. (12))."""
TARGET_RADIUS = 0.2
"""Targets are drawn uniformly in the disk of this radius (by rejection, as gymnasium does)."""
FRAME_SKIP = 2
EPISODE_STEPS = 50
SUCCESS_DISTANCE = 0.02
"""A final fingertip–target distance below this counts as a success (evaluate.py)."""


def check_num_joints(num_joints: int, name: str = "num_joints") -> int:
    if not isinstance(num_joints, (int, np.integer)) or not MIN_JOINTS <= num_joints <= MAX_JOINTS:
        raise ValueError(f"{name} must be an integer in {MIN_JOINTS}..{MAX_JOINTS}, got {num_joints!r}")
    return int(num_joints)


@dataclasses.dataclass(frozen=True)
class StateLayout:
    """Which observation indices belong to which joint, and which are common (eq. (8), (12)).

    Joints are numbered 1..N as in the paper. Nothing downstream hard-codes an index.
    """

    num_joints: int

    def __post_init__(self) -> None:
        check_num_joints(self.num_joints)

    GROUPS = ("cos", "sin", "vel")
    """The per-joint groups, in observation order."""
    COMMON = ("x_f", "y_f", "z_f", "x_t", "y_t", "z_t")
    """The joint-independent dims (s_common), in observation order."""

    @property
    def dim(self) -> int:
        return 3 * self.num_joints + len(self.COMMON)

    def group(self, name: str) -> np.ndarray:
        """Indices of one per-joint group ('cos', 'sin' or 'vel'), joints 1..N in order."""
        g = self.GROUPS.index(name)
        return np.arange(g * self.num_joints, (g + 1) * self.num_joints)

    def joint(self, j: int) -> np.ndarray:
        """Indices [cos θj, sin θj, θ̇j] of joint j (1-based)."""
        if not 1 <= j <= self.num_joints:
            raise ValueError(f"joint must be in 1..{self.num_joints}, got {j!r}")
        return np.array([g * self.num_joints + j - 1 for g in range(3)])

    @property
    def joint_dims(self) -> np.ndarray:
        return np.arange(3 * self.num_joints)

    @property
    def common(self) -> np.ndarray:
        return np.arange(3 * self.num_joints, self.dim)

    @property
    def fingertip(self) -> np.ndarray:
        return self.common[:3]

    @property
    def target(self) -> np.ndarray:
        return self.common[3:]

    def first_joints(self, m: int) -> np.ndarray:
        """Indices of joints 1..m ([cos θj, sin θj, θ̇j] each, in order) and then the target."""
        return np.concatenate([*(self.joint(j) for j in range(1, m + 1)), self.target])

    def base_joints(self, m: int) -> np.ndarray:
        """Indices that give this state the m-joint layout of its first m joints: their cos, sin and θ̇ groups, then
        the common dims (the state as an m-joint arm at the same base would read it, the last joints dropped)."""
        if not 1 <= m <= self.num_joints:
            raise ValueError(f"m must be in 1..{self.num_joints}, got {m!r}")
        return np.concatenate([self.group(g)[:m] for g in self.GROUPS] + [self.common])

    @property
    def names(self) -> list[str]:
        """The paper's dimension names (eq. (12)), e.g. 'cos θ1', 'θ̇2', 'x_f'."""
        n = range(1, self.num_joints + 1)
        return [f"cos θ{j}" for j in n] + [f"sin θ{j}" for j in n] + [f"θ̇{j}" for j in n] + list(self.COMMON)

    def to_dict(self) -> dict[str, Any]:
        return {"num_joints": self.num_joints, "dim": self.dim, "names": self.names}


def build_spec(num_joints: int) -> mujoco.MjSpec:
    """The reacher as an ``MjSpec``: a loop over links, gymnasium Reacher-v5's parameters."""
    n = check_num_joints(num_joints)
    link = ARM_LENGTH / n
    spec = mujoco.MjSpec()
    spec.modelname = f"reacher{n}"
    spec.compiler.degree = False
    spec.option.timestep = 0.01
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = [0, 0, -9.81]
    spec.default.joint.armature = 1.0
    spec.default.joint.damping = [1.0, 0, 0]  # MuJoCo 4: [linear, ...] coefficients
    spec.default.geom.contype = 0
    spec.default.geom.friction = [1, 0.1, 0.1]
    spec.default.geom.rgba = [0.7, 0.7, 0, 1]

    world = spec.worldbody
    world.add_geom(name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 10],
                   conaffinity=0, rgba=[0.9, 0.9, 0.9, 1])
    corners = [(-0.3, -0.3), (0.3, -0.3), (0.3, 0.3), (-0.3, 0.3)]
    for side, (a, b) in zip("SENW", zip(corners, corners[1:] + corners[:1])):
        world.add_geom(name=f"side{side}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.02, 0, 0],
                       fromto=[*a, 0.01, *b, 0.01], conaffinity=0, rgba=[0.9, 0.4, 0.6, 1])
    world.add_geom(name="root", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.011, 0, 0],
                   fromto=[0, 0, 0, 0, 0, 0.02], conaffinity=0, rgba=[0.9, 0.4, 0.6, 1])

    parent, pos = world, [0, 0, ARM_HEIGHT]
    for i in range(n):
        body = parent.add_body(name=f"body{i}", pos=pos)
        body.add_joint(name=f"joint{i}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                       limited=mujoco.mjtLimited.mjLIMITED_FALSE if i == 0 else mujoco.mjtLimited.mjLIMITED_TRUE,
                       range=[-3.0, 3.0])
        body.add_geom(name=f"link{i}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.01, 0, 0],
                      fromto=[0, 0, 0, link, 0, 0], rgba=[0.0, 0.4, 0.6, 1])
        parent, pos = body, [link, 0, 0]
    tip = parent.add_body(name="fingertip", pos=[link + FINGERTIP_OFFSET, 0, 0])
    tip.add_geom(name="fingertip", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0], rgba=[0.0, 0.8, 0.6, 1])

    target = world.add_body(name="target", pos=[0.1, -0.1, ARM_HEIGHT])
    for axis, ref, name in (([1, 0, 0], 0.1, "target_x"), ([0, 1, 0], -0.1, "target_y")):
        target.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis, ref=ref, armature=0,
                         damping=[0, 0, 0], stiffness=[0, 0, 0], limited=mujoco.mjtLimited.mjLIMITED_TRUE, range=[-0.27, 0.27])
    target.add_geom(name="target", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.009, 0, 0], conaffinity=0,
                    contype=0, rgba=[0.9, 0.2, 0.2, 1])

    for i in range(n):
        spec.add_actuator(name=f"motor{i}", target=f"joint{i}", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gear=[200.0, 0, 0, 0, 0, 0], ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                          ctrlrange=[-1.0, 1.0])
    world.add_camera(name="top", pos=[0, 0, 0.75], quat=[1, 0, 0, 0])
    return spec


TARGET_STREAM = 0x7A59E7
"""Targets come from their own RNG stream, seeded ``[seed, TARGET_STREAM]``: env seed s gives the same
target sequence to every body, which pairs SA and TA episodes in time (CCA, AE) and scores every
body on the same evaluation targets."""


def target_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng([seed, TARGET_STREAM])


def sample_initial_state(rng: np.random.Generator, targets: np.random.Generator,
                         num_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """(qpos, qvel) of a fresh episode, drawn as gymnasium Reacher-v5 draws them.

    Joint angles U(-0.1, 0.1) and velocities U(-0.005, 0.005) from ``rng``; the target uniform in
    the disk of radius 0.2, by rejection, from ``targets``. The last two qpos/qvel entries are the
    target's slide joints.
    """
    nq = num_joints + 2
    qpos = rng.uniform(-0.1, 0.1, size=nq)
    while True:
        goal = targets.uniform(-TARGET_RADIUS, TARGET_RADIUS, size=2)
        if np.linalg.norm(goal) < TARGET_RADIUS:
            break
    qpos[-2:] = goal
    qvel = rng.uniform(-0.005, 0.005, size=nq)
    qvel[-2:] = 0.0
    return qpos, qvel


def link_lengths(num_joints: int) -> np.ndarray:
    """Each link's length from its joint to the next joint, the last one to the fingertip."""
    lengths = np.full(num_joints, ARM_LENGTH / num_joints)
    lengths[-1] += FINGERTIP_OFFSET
    return lengths


def fingertip_xy(qpos: np.ndarray, num_joints: int) -> np.ndarray:
    """Planar forward kinematics of the fingertip, batched over leading dims: (..., nq) → (..., 2)."""
    lengths = link_lengths(num_joints)
    phi = np.cumsum(qpos[..., :num_joints], axis=-1)
    return np.stack([(lengths * np.cos(phi)).sum(-1), (lengths * np.sin(phi)).sum(-1)], axis=-1)


def observe(qpos: np.ndarray, qvel: np.ndarray, num_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (12)/(13) observations and fingertip–target distances, batched: (..., nq) → (..., 3N+6), (...)."""
    n = num_joints
    theta = qpos[..., :n]
    tip = fingertip_xy(qpos, n)
    target = qpos[..., n:n + 2]
    z = np.full(theta.shape[:-1] + (1,), ARM_HEIGHT)
    obs = np.concatenate([np.cos(theta), np.sin(theta), qvel[..., :n], tip, z, target, z], axis=-1)
    return obs.astype(np.float32), np.linalg.norm(tip - target, axis=-1)


def reward_terms(distance: np.ndarray, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gymnasium Reacher's reward parts: (−‖fingertip − target‖₂, −Σ a²), batched."""
    return -distance, -np.square(action).sum(-1)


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


def clip_actions(actions: np.ndarray) -> np.ndarray:
    """A policy's batched actions (K, N) clipped to the action box [-1, 1]; NaN and ±inf are refused first.

    The check runs on what the policy produced: ``np.clip`` keeps NaN (the env would refuse it) but
    turns ±inf into a valid-looking ±1.
    """
    if not np.isfinite(actions).all():
        raise nonfinite_action_error(actions, batched=True)
    return np.clip(actions, -1.0, 1.0)


def _spaces(num_joints: int) -> tuple[spaces.Box, spaces.Box]:
    dim = StateLayout(num_joints).dim
    obs = spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float32)
    act = spaces.Box(-1.0, 1.0, shape=(num_joints,), dtype=np.float32)
    return obs, act


class ReacherEnv(gym.Env):
    """One N-joint reacher; registered as ``xdimlib/Reacher-v0``. As gymnasium's Reacher-v5, it never
    terminates and ends its episodes through gymnasium's TimeLimit: ``gym.make`` truncates at 50 steps
    (``EPISODE_STEPS``; ``max_episode_steps=N`` sets another limit), a bare ``ReacherEnv`` never.

    ``step`` refuses an action holding NaN or ±inf (ValueError naming the joint) before the state changes.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, num_joints: int = 2, render_mode: str | None = None, width: int = 480, height: int = 480,
                 **unknown: object):
        if unknown:  # gym.make passes its keywords through: name the ones this env takes
            raise TypeError(f"xdimlib/Reacher-v0 takes no keyword {', '.join(map(repr, unknown))}; its keywords are "
                            f"num_joints (2..{MAX_JOINTS}), render_mode (None or 'rgb_array'), width, height")
        self.num_joints = check_num_joints(num_joints)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.layout = StateLayout(self.num_joints)
        self.model = build_spec(self.num_joints).compile()
        self.data = mujoco.MjData(self.model)
        self.observation_space, self.action_space = _spaces(self.num_joints)
        self._size = (width, height)
        self._renderer: mujoco.Renderer | None = None
        self._targets: np.random.Generator | None = None
        self._lengths = link_lengths(self.num_joints)
        self._out = np.zeros(self.layout.dim, np.float32)
        self._qpos, self._qvel, self._ctrl = self.data.qpos, self.data.qvel, self.data.ctrl  # views of MjData's buffers

    def _obs(self) -> tuple[np.ndarray, float]:
        """:func:`observe` for one arm, written into a buffer (the same values, bit for bit; a single env's
        step is mostly such small-array overhead, so the calls are the ufuncs themselves)."""
        n, q, out, lengths = self.num_joints, self._qpos, self._out, self._lengths
        theta = q[:n]
        phi = theta.cumsum()
        tip_x, tip_y = np.add.reduce(lengths * np.cos(phi)), np.add.reduce(lengths * np.sin(phi))
        out[:n], out[n:2 * n], out[2 * n:3 * n] = np.cos(theta), np.sin(theta), self._qvel[:n]
        out[3 * n:] = tip_x, tip_y, ARM_HEIGHT, q[n], q[n + 1], ARM_HEIGHT
        dx, dy = tip_x - q[n], tip_y - q[n + 1]
        return out.copy(), math.sqrt(dx * dx + dy * dy)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None or self._targets is None:
            self._targets = target_rng(int(self.np_random.integers(2**63)) if seed is None else seed)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:], self.data.qvel[:] = sample_initial_state(self.np_random, self._targets, self.num_joints)
        mujoco.mj_forward(self.model, self.data)
        obs, dist = self._obs()
        return obs, {"distance": dist}

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if not np.isfinite(action).all():  # MuJoCo would only warn, and the rewards turn NaN
            raise nonfinite_action_error(action, batched=False)
        self._ctrl[:] = action
        mujoco.mj_step(self.model, self.data, nstep=FRAME_SKIP)
        obs, dist = self._obs()
        r_dist, r_ctrl = -dist, -float(np.add.reduce(np.square(action)))  # reward_terms, on scalars
        info = {"reward_dist": r_dist, "reward_ctrl": r_ctrl, "distance": dist}
        return obs, r_dist + r_ctrl, False, False, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, height=self._size[1], width=self._size[0])
        mujoco.mj_forward(self.model, self.data)
        self._renderer.update_scene(self.data, camera="top")
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class BatchedReacherEnv(VectorEnv):
    """K reachers stepped together in one process (``vectorization_mode="vector_entry_point"``).

    The state of all K arms lives in one (K, nstate) array and is advanced by one
    ``mujoco.rollout`` call per step (``num_threads`` physics threads; 1 by default so that
    parallel runs of a sweep do not compete); observations and rewards are computed in numpy. Env i is
    seeded with ``seed + i``, so its transitions equal ``ReacherEnv().reset(seed=seed + i)``'s.
    Episodes are truncated after ``max_episode_steps`` (50, as ``gym.make_vec`` passes the registered
    limit). Autoreset is same-step by default (what PPO here uses: a truncated env's last observation is
    in ``info["final_obs"]``, the returned one starts the next episode); ``autoreset_mode="NextStep"``
    gives gymnasium's next-step mode, which its vector wrappers need (the step after a truncation
    resets that env, ignores its action and returns reward 0). Env
    seed s yields the same targets for every number of joints (``TARGET_STREAM``). ``step`` refuses
    actions holding NaN or ±inf (ValueError naming the env and joint) before any state changes.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 64, num_joints: int = 2, num_threads: int = 1,
                 render_mode: str | None = None, max_episode_steps: int = EPISODE_STEPS,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP):
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if not isinstance(max_episode_steps, (int, np.integer)) or max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be a positive integer, got {max_episode_steps!r}")
        self.max_episode_steps = int(max_episode_steps)
        modes = (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP)
        if AutoresetMode(autoreset_mode) not in modes:
            raise ValueError(f"autoreset_mode must be one of {', '.join(m.value for m in modes)}, got {autoreset_mode!r}")
        self.metadata = {**self.metadata, "autoreset_mode": AutoresetMode(autoreset_mode)}
        self._next_step = self.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
        if render_mode is not None:
            raise ValueError("BatchedReacherEnv does not render; use ReacherEnv(render_mode='rgb_array')")
        self.num_envs = int(num_envs)
        self.num_joints = check_num_joints(num_joints)
        self.layout = StateLayout(self.num_joints)
        self.model = build_spec(self.num_joints).compile()
        self._data = mujoco.MjData(self.model)
        if not isinstance(num_threads, (int, np.integer)) or num_threads < 1:
            raise ValueError(f"num_threads must be a positive integer, got {num_threads!r}")
        self.num_threads = int(num_threads)
        self._models = [self.model] * self.num_envs
        self._datas = [self._data] + [mujoco.MjData(self.model) for _ in range(self.num_threads - 1)]
        # nthread=0: the calling thread steps all K arms; more threads split them in chunks.
        self._rollout = mujoco.rollout.Rollout(nthread=0 if self.num_threads == 1 else self.num_threads)
        self.single_observation_space, self.single_action_space = _spaces(self.num_joints)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.num_envs, self.layout.dim), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (self.num_envs, self.num_joints), np.float32)
        self._spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self._nstate = mujoco.mj_stateSize(self.model, self._spec)
        nq = self.model.nq
        self._qpos = slice(1, 1 + nq)  # FULLPHYSICS state: [time, qpos, qvel, act, ...]
        self._qvel = slice(1 + nq, 1 + nq + self.model.nv)
        self._state = np.zeros((self.num_envs, self._nstate))
        self._out = np.zeros((self.num_envs, FRAME_SKIP, self._nstate))
        self._sensor = np.zeros((self.num_envs, FRAME_SKIP, 0))
        self._ctrl = np.zeros((self.num_envs, FRAME_SKIP, self.model.nu))
        self._t = np.zeros(self.num_envs, dtype=np.int64)
        self._pending = np.zeros(self.num_envs, dtype=bool)
        """Next-step autoreset: the envs whose episode ended on the last step (reset by the next one)."""
        self._rngs: list[np.random.Generator] = [np.random.default_rng() for _ in range(self.num_envs)]
        self._targets: list[np.random.Generator] = [target_rng(int(r.integers(2**63))) for r in self._rngs]
        mujoco.mj_resetData(self.model, self._data)
        mujoco.mj_getState(self.model, self._data, self._state[0], self._spec)
        self._state[:] = self._state[0]

    def _reset_env(self, i: int) -> None:
        qpos, qvel = sample_initial_state(self._rngs[i], self._targets[i], self.num_joints)
        self._state[i, 0] = 0.0
        self._state[i, self._qpos] = qpos
        self._state[i, self._qvel] = qvel
        self._t[i] = 0

    def get_state(self) -> dict[str, Any]:
        """The arms' physics state, step counters and RNG states (for checkpoints)."""
        return {"state": self._state.copy(), "t": self._t.copy(), "pending": self._pending.copy(),
                "rngs": json.dumps([r.bit_generator.state for r in self._rngs + self._targets])}

    def set_state(self, state: dict[str, Any]) -> None:
        if state["state"].shape != self._state.shape:
            raise ValueError(f"env state has shape {state['state'].shape}, expected {self._state.shape}")
        self._state[:], self._t[:] = state["state"], state["t"]
        self._pending[:] = state.get("pending", False)  # same-step checkpoints written before it existed lack it
        for rng, s in zip(self._rngs + self._targets, json.loads(state["rngs"]), strict=True):
            rng.bit_generator.state = s

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, (int, np.integer)) else list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed list has {len(seeds)} entries, expected num_envs={self.num_envs}")
            self._rngs = [np.random.default_rng(s) for s in seeds]
            self._targets = [target_rng(s) for s in seeds]
        for i in range(self.num_envs):
            self._reset_env(i)
        self._pending[:] = False
        obs, dist = observe(self._state[:, self._qpos], self._state[:, self._qvel], self.num_joints)
        return obs, {"distance": dist}

    def step(self, actions):
        actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, self.num_joints)
        if not np.isfinite(actions).all():  # one check of the whole batch; the details only on failure
            raise nonfinite_action_error(actions, batched=True)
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
        obs, dist = observe(self._state[:, self._qpos], self._state[:, self._qvel], self.num_joints)
        r_dist, r_ctrl = reward_terms(dist, actions)
        if len(pending):
            r_dist[pending], r_ctrl[pending] = 0.0, 0.0
        truncated = self._t >= self.max_episode_steps
        info: dict[str, Any] = {"reward_dist": r_dist, "reward_ctrl": r_ctrl, "distance": dist}
        if self._next_step:
            self._pending[:] = truncated
        elif truncated.any():
            info["final_obs"], info["_final_obs"] = obs.copy(), truncated.copy()
            for i in np.flatnonzero(truncated):
                self._reset_env(i)
            obs[truncated] = observe(self._state[truncated][:, self._qpos], self._state[truncated][:, self._qvel],
                                     self.num_joints)[0]
        return obs, (r_dist + r_ctrl).astype(np.float64), np.zeros(self.num_envs, bool), truncated, info
