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

Both envs start MuJoCo's constraint solver cold every step (a zero ``qacc_warmstart``): ``mujoco.rollout`` does so
at each call, and the single env does the same, so single and batched trajectories are the same bit for bit.
Gymnasium carries the warm start over from step to step; once a hinge has touched its ±100° limit, our states and
Swimmer-v5's differ by rounding, which the swimmer's dynamics amplify slowly (about 1e-14 after 300 steps of
random actions, 1e-10 after 1000).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from .base import BatchedMujocoEnv, MujocoEnv, check_count, nonfinite_action_error

MIN_LINKS, MAX_LINKS = 3, 6
"""The bodies: 3 links (Swimmer-v5's) to 6."""
LINK_LENGTH = 1.0
"""Every link's length (gymnasium's capsules, each 1 long)."""
LINK_RADIUS = 0.1
"""Every capsule's radius."""
LINK_DENSITY = 1000.0
"""kg/m³ of the links: each capsule weighs 35.6 kg, so the centre of mass is the mean of the link centres."""
FRONT_OFFSET = 0.5
"""The front link spans FRONT_OFFSET to FRONT_OFFSET + LINK_LENGTH ahead of its origin; hinge 1 sits at its rear end."""
FLUID_DENSITY = 4000.0
"""kg/m³ of the fluid (MuJoCo's ``option.density``; its drag acts on each body's equivalent inertia box)."""
FLUID_VISCOSITY = 0.1
"""The fluid's viscosity (``option.viscosity``)."""
TIMESTEP = 0.01
"""Seconds per physics step (RK4)."""
FRAME_SKIP = 4
"""Physics steps per env step."""
DT = TIMESTEP * FRAME_SKIP
"""Seconds per env step (Swimmer-v5's ``dt``)."""
ARMATURE = 0.1
"""Armature of every joint, the slides included (Swimmer-v5's joint default)."""
HINGE_RANGE = 100.0
"""Each actuated hinge is limited to ±HINGE_RANGE degrees."""
GEAR = 150.0
"""Torque of each hinge's motor at action 1 (actions are clamped to [-1, 1])."""
EPISODE_STEPS = 1000
"""Env steps an episode lasts (then truncated), as Swimmer-v5's."""
FORWARD_REWARD_WEIGHT = 1.0
"""Reward per unit of the front's x velocity."""
CTRL_COST_WEIGHT = 1e-4
"""Cost per unit of Σ a²."""
RESET_NOISE_SCALE = 0.1
"""Every qpos and qvel entry starts uniform in ±RESET_NOISE_SCALE (qpos, then qvel, from the env's RNG)."""


def check_num_links(num_links: int, name: str = "num_links") -> int:
    return check_count(num_links, name, MIN_LINKS, MAX_LINKS)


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
    AT_REST = (0.0, 0.0)
    """Each group's value for a hinge straight and at rest (on-manifold state shaping)."""
    check_size = staticmethod(check_num_links)
    """The size a layout is made from, checked: its number of links."""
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

    def base_joints(self, m: int) -> np.ndarray:
        """Indices that give this state the m-link layout of its first m links: the front's orientation and the first
        m − 1 hinge angles, then the front's velocities and the first m − 1 hinge velocities (the state as an m-link
        swimmer would read it, its last links dropped)."""
        if not 1 <= m <= self.num_links:
            raise ValueError(f"m must be in 1..{self.num_links}, got {m!r}")
        return np.concatenate([self.angles[:m], self.velocities[:m + 2]])

    @property
    def names(self) -> list[str]:
        """Every dim's name, in observation order, e.g. 'θ0', 'θ2', 'ẋ0', 'θ̇1'."""
        n = range(1, self.num_links)
        return ["θ0", *(f"θ{j}" for j in n), "ẋ0", "ẏ0", "θ̇0", *(f"θ̇{j}" for j in n)]

    def to_dict(self) -> dict[str, Any]:
        return {"num_links": self.num_links, "dim": self.dim, "names": self.names}


def build_swimmer_spec(num_links: int) -> mujoco.MjSpec:
    """The swimmer as an ``MjSpec``: a loop over links, gymnasium Swimmer-v5's parameters.

    Only names and looks differ from gymnasium's ``swimmer.xml``: the links after the front are ``link1``.. (its
    ``mid``, ``back``), the motors are named, and plain colours and a checker floor stand for its textured
    materials and skybox.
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


def headings(obs: np.ndarray, num_links: int) -> np.ndarray:
    """φ_i = θ0 + … + θi, the heading of every link, batched: (..., 2N + 2) observations → (..., N)."""
    return np.cumsum(obs[..., SwimmerLayout(num_links).angles], axis=-1)


def com_position(front_xy: np.ndarray, obs: np.ndarray, num_links: int) -> np.ndarray:
    """The centre of mass (x, y), batched: the front's origin (..., 2) (``info``'s x_position, y_position) and the
    observation (..., 2N + 2) → (..., 2); :func:`com_weights`' sum."""
    phi, w = headings(obs, num_links), com_weights(num_links)
    return front_xy + np.stack([(w * np.cos(phi)).sum(-1), (w * np.sin(phi)).sum(-1)], axis=-1)


def com_velocity(obs: np.ndarray, num_links: int) -> np.ndarray:
    """z_task of locomotion: the centre of mass's (ẋ, ẏ), batched: (..., 2N + 2) observations → (..., 2).

    The time derivative of :func:`com_weights`' centre: (ẋ0, ẏ0) + Σ_i w_i φ̇_i (−sin φ_i, cos φ_i). Not an
    observation dim, but a function of the observation (angles and velocities, not x0, y0), so stored
    demonstrations give it too; from float32 observations it is good to about 1e-6.
    """
    phi, vel = headings(obs, num_links), obs[..., SwimmerLayout(num_links).velocities]
    omega = np.cumsum(vel[..., 2:], axis=-1)
    w = com_weights(num_links) * omega
    return vel[..., :2] + np.stack([-(w * np.sin(phi)).sum(-1), (w * np.cos(phi)).sum(-1)], axis=-1)


def position_info(xy: np.ndarray) -> dict[str, np.ndarray]:
    """Swimmer-v5's position keys of ``info``, batched: the front's origin (..., 2)."""
    return {"x_position": xy[..., 0], "y_position": xy[..., 1], "distance_from_origin": np.linalg.norm(xy, axis=-1)}


def step_terms(xy_before: np.ndarray, xy_after: np.ndarray,
               action: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Swimmer-v5's reward and step ``info``, batched: the front's origin (..., 2) before and after the step, the
    actions (..., N − 1).

    reward = reward_forward + reward_ctrl, reward_forward = FORWARD_REWARD_WEIGHT · x_velocity and
    reward_ctrl = −CTRL_COST_WEIGHT · Σ a² (the action as given: MuJoCo clamps it to [-1, 1], the cost does not).
    """
    velocity = (xy_after - xy_before) / DT
    forward = FORWARD_REWARD_WEIGHT * velocity[..., 0]
    ctrl = -CTRL_COST_WEIGHT * np.square(action).sum(-1)
    info = {**position_info(xy_after), "x_velocity": velocity[..., 0], "y_velocity": velocity[..., 1],
            "reward_forward": forward, "reward_ctrl": ctrl}
    return forward + ctrl, info


def _floats(info: dict[str, np.ndarray]) -> dict[str, float]:
    """One env's ``info`` (0-d arrays) as Python floats."""
    return {key: float(value) for key, value in info.items()}


def _spaces(num_links: int) -> tuple[spaces.Box, spaces.Box]:
    layout = SwimmerLayout(num_links)
    obs = spaces.Box(-np.inf, np.inf, shape=(layout.dim,), dtype=np.float32)
    act = spaces.Box(-1.0, 1.0, shape=(layout.num_joints,), dtype=np.float32)
    return obs, act


class SwimmerEnv(MujocoEnv):
    """One N-link swimmer; registered as ``xdimlib/Swimmer-v0``. As gymnasium's Swimmer-v5, it never terminates
    and ends its episodes through gymnasium's TimeLimit: ``gym.make`` truncates at 1000 steps (``EPISODE_STEPS``;
    ``max_episode_steps=N`` sets another limit), a bare ``SwimmerEnv`` never.

    Observations are float32 (Swimmer-v5's are float64), as the reacher's and what PPO stores. ``step`` refuses an
    action holding NaN or ±inf (ValueError naming the joint) before the state changes.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1 / DT)}
    env_id, keywords, camera = "xdimlib/Swimmer-v0", f"num_links ({MIN_LINKS}..{MAX_LINKS})", "track"

    def __init__(self, num_links: int = 3, render_mode: str | None = None, width: int = 480, height: int = 480,
                 **unknown: object):
        super().__init__(render_mode, width, height, unknown)
        self.num_links = check_num_links(num_links)
        self.model = build_swimmer_spec(self.num_links).compile()
        self.data = mujoco.MjData(self.model)
        self.layout = SwimmerLayout(self.num_links)
        self.observation_space, self.action_space = _spaces(self.num_links)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:], self.data.qvel[:] = sample_initial_state(self.np_random, self.num_links)
        mujoco.mj_forward(self.model, self.data)
        return observe(self.data.qpos, self.data.qvel), _floats(position_info(self.data.qpos[:2]))

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if not np.isfinite(action).all():  # MuJoCo would only warn, and the rewards turn NaN
            raise nonfinite_action_error(action, batched=False)
        xy_before = self.data.qpos[:2].copy()
        self.data.ctrl[:] = action
        self.data.qacc_warmstart[:] = 0.0  # a cold constraint solver, as mujoco.rollout's (see the module docstring)
        mujoco.mj_step(self.model, self.data, nstep=FRAME_SKIP)
        reward, info = step_terms(xy_before, self.data.qpos[:2].copy(), action)
        return observe(self.data.qpos, self.data.qvel), float(reward), False, False, _floats(info)

class BatchedSwimmerEnv(BatchedMujocoEnv):
    """K swimmers stepped together in one process (:class:`~xdimlib.sim.batched.BatchedMujocoEnv`), as
    :class:`~xdimlib.sim.envs.BatchedReacherEnv` steps reachers; ``info`` holds Swimmer-v5's keys, one array each.

    Env i is seeded with ``seed + i``, so its transitions equal ``SwimmerEnv().reset(seed=seed + i)``'s. Episodes are
    truncated after ``max_episode_steps`` (1000, as ``gym.make_vec`` passes the registered limit). The step that
    resets an env in next-step autoreset mode earns reward 0 and zero velocities.
    """

    single_env = "SwimmerEnv"
    progress = "x_position"

    def __init__(self, num_envs: int = 64, num_links: int = 3, num_threads: int = 1,
                 render_mode: str | None = None, max_episode_steps: int = EPISODE_STEPS,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP):
        self.num_links = check_num_links(num_links)
        self.layout = SwimmerLayout(self.num_links)
        super().__init__(build_swimmer_spec(self.num_links).compile(), _spaces(self.num_links), FRAME_SKIP, num_envs,
                         num_threads, render_mode, max_episode_steps, autoreset_mode)

    def _seed(self, seeds: list[int] | None) -> None:
        self._rngs = [np.random.default_rng(s) for s in (seeds or [None] * self.num_envs)]

    def _generators(self) -> list[np.random.Generator]:
        return self._rngs

    def _initial_state(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        return sample_initial_state(self._rngs[i], self.num_links)

    def _observe(self, envs: np.ndarray | slice = slice(None)) -> np.ndarray:
        return observe(self._state[envs, self._qpos], self._state[envs, self._qvel])

    def _front_xy(self) -> np.ndarray:
        """The front's origin (the slides, qpos[0:2]) of every env, a copy: ``info`` must not change with the state."""
        return self._state[:, self._qpos][:, :2].copy()

    def _reset_info(self) -> dict[str, np.ndarray]:
        return position_info(self._front_xy())

    def _before_step(self) -> np.ndarray:
        return self._front_xy()

    def _transition(self, before: np.ndarray, actions: np.ndarray,
                    pending: np.ndarray | tuple) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
        rewards, info = step_terms(before, self._front_xy(), actions)
        if len(pending):  # no transition: its "before" is the last episode's end
            for key in ("x_velocity", "y_velocity", "reward_forward", "reward_ctrl"):
                info[key][pending] = 0.0
            rewards[pending] = 0.0
        return self._observe(), rewards, info
