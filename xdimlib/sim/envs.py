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
import math
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from .base import BatchedMujocoEnv, MujocoEnv, check_count, nonfinite_action_error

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
    return check_count(num_joints, name, MIN_JOINTS, MAX_JOINTS)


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
    AT_REST = (1.0, 0.0, 0.0)
    """Each group's value for a joint at θ = 0 and at rest (on-manifold state shaping)."""
    check_size = staticmethod(check_num_joints)
    """The size a layout is made from, checked: its number of joints."""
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


class ReacherEnv(MujocoEnv):
    """One N-joint reacher; registered as ``xdimlib/Reacher-v0``. As gymnasium's Reacher-v5, it never
    terminates and ends its episodes through gymnasium's TimeLimit: ``gym.make`` truncates at 50 steps
    (``EPISODE_STEPS``; ``max_episode_steps=N`` sets another limit), a bare ``ReacherEnv`` never.

    ``step`` refuses an action holding NaN or ±inf (ValueError naming the joint) before the state changes.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    env_id, keywords, camera = "xdimlib/Reacher-v0", f"num_joints (2..{MAX_JOINTS})", "top"

    def __init__(self, num_joints: int = 2, render_mode: str | None = None, width: int = 480, height: int = 480,
                 **unknown: object):
        super().__init__(render_mode, width, height, unknown)
        self.num_joints = check_num_joints(num_joints)
        self.model = build_spec(self.num_joints).compile()
        self.data = mujoco.MjData(self.model)
        self.layout = StateLayout(self.num_joints)
        self.observation_space, self.action_space = _spaces(self.num_joints)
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

class BatchedReacherEnv(BatchedMujocoEnv):
    """K reachers stepped together in one process (:class:`~xdimlib.sim.batched.BatchedMujocoEnv`).

    Env i is seeded with ``seed + i``, so its transitions equal ``ReacherEnv().reset(seed=seed + i)``'s. Episodes
    are truncated after ``max_episode_steps`` (50, as ``gym.make_vec`` passes the registered limit). Same-step
    autoreset is what PPO here uses; next-step autoreset returns reward 0 on the step that resets. Env seed s yields
    the same targets for every number of joints (``TARGET_STREAM``).
    """

    single_env = "ReacherEnv"
    progress = "distance"

    def __init__(self, num_envs: int = 64, num_joints: int = 2, num_threads: int = 1,
                 render_mode: str | None = None, max_episode_steps: int = EPISODE_STEPS,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP):
        self.num_joints = check_num_joints(num_joints)
        self.layout = StateLayout(self.num_joints)
        super().__init__(build_spec(self.num_joints).compile(), _spaces(self.num_joints), FRAME_SKIP, num_envs,
                         num_threads, render_mode, max_episode_steps, autoreset_mode)

    def _seed(self, seeds: list[int] | None) -> None:
        if seeds is None:
            self._rngs = [np.random.default_rng() for _ in range(self.num_envs)]
            self._targets = [target_rng(int(r.integers(2**63))) for r in self._rngs]
        else:
            self._rngs = [np.random.default_rng(s) for s in seeds]
            self._targets = [target_rng(s) for s in seeds]

    def _generators(self) -> list[np.random.Generator]:
        return self._rngs + self._targets

    def _initial_state(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        return sample_initial_state(self._rngs[i], self._targets[i], self.num_joints)

    def _observe(self, envs: np.ndarray | slice = slice(None)) -> np.ndarray:
        return observe(self._state[envs, self._qpos], self._state[envs, self._qvel], self.num_joints)[0]

    def _reset_info(self) -> dict[str, np.ndarray]:
        return {"distance": observe(self._state[:, self._qpos], self._state[:, self._qvel], self.num_joints)[1]}

    def _transition(self, before: None, actions: np.ndarray,
                    pending: np.ndarray | tuple) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
        obs, dist = observe(self._state[:, self._qpos], self._state[:, self._qvel], self.num_joints)
        r_dist, r_ctrl = reward_terms(dist, actions)
        if len(pending):
            r_dist[pending], r_ctrl[pending] = 0.0, 0.0
        info: dict[str, Any] = {"reward_dist": r_dist, "reward_ctrl": r_ctrl, "distance": dist}
        return obs, (r_dist + r_ctrl).astype(np.float64), info
