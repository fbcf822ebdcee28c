import dataclasses
from types import SimpleNamespace

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import xdimlib  # noqa: F401  (registers xdimlib/Swimmer-v0)
from xdimlib.imitation.ail import AILConfig, AILTrainer
from xdimlib.learn.evaluate import EVAL_SEED, evaluate, random_policy
from xdimlib.learn.experts import SWIMMER_PPO, ExpertConfig, load_demos, load_expert, make_demos, train_expert
from xdimlib.learn.ppo import Agent, PPOConfig
from xdimlib.pipeline.runs import expert_config, expert_dir, expert_fields
from xdimlib.sim.swimmer import (
    EPISODE_STEPS,
    BatchedSwimmerEnv,
    SwimmerEnv,
    SwimmerLayout,
    build_swimmer_spec,
    com_position,
    com_velocity,
    observe,
)

LINKS = range(3, 7)
SMALL_PPO = PPOConfig(num_envs=8, minibatch_size=400, update_epochs=1)
VISUAL = ("name", "mat_", "tex_", "light_", "geom_matid")
"""MjModel arrays that only name things or set their looks (materials, textures, lights)."""


def random_state(rng: np.random.Generator, model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """A (qpos, qvel) far outside what the reset draws: every angle in ±2 rad, velocities of a few units."""
    return rng.uniform(-2, 2, model.nq), rng.normal(0, 2, model.nv)


@pytest.mark.parametrize("n", LINKS)
def test_check_env_every_link_count(n):
    env = gym.make("xdimlib/Swimmer-v0", num_links=n)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (2 * n + 2,) and env.action_space.shape == (n - 1,)
    assert env.spec.max_episode_steps == EPISODE_STEPS == 1000


def test_three_links_compile_to_gymnasiums_swimmer_v5_model():
    """Every number of the compiled model that reaches the physics equals gymnasium's swimmer.xml's, bit for bit."""
    ours, theirs = build_swimmer_spec(3).compile(), gym.make("Swimmer-v5").unwrapped.model
    arrays = [name for name in dir(ours) if isinstance(getattr(ours, name, None), np.ndarray)
              and not name.startswith(("_", *VISUAL))]  # (``_sizes`` counts the textures' bytes)
    assert {"body_mass", "body_inertia", "jnt_range", "dof_armature", "actuator_gear", "geom_size"} <= set(arrays)
    for name in arrays:
        np.testing.assert_array_equal(getattr(ours, name), getattr(theirs, name), err_msg=name)
    for name in ("timestep", "density", "viscosity", "integrator", "gravity", "wind", "solver", "tolerance"):
        np.testing.assert_array_equal(getattr(ours.opt, name), getattr(theirs.opt, name), err_msg=name)


def test_three_links_behave_like_gymnasium_swimmer_v5(rng):
    ours, theirs = gym.make("xdimlib/Swimmer-v0").unwrapped, gym.make("Swimmer-v5").unwrapped
    # the same seed draws the same start: both draw qpos then qvel, U(±0.1) each, from reset(seed)'s np_random
    obs, info = ours.reset(seed=3)
    their_obs, their_info = theirs.reset(seed=3)
    np.testing.assert_array_equal(ours.data.qpos, theirs.data.qpos)
    np.testing.assert_array_equal(ours.data.qvel, theirs.data.qvel)
    np.testing.assert_array_equal(obs, their_obs.astype(np.float32))  # ours are float32, theirs float64
    assert info == their_info
    limited = False
    for _ in range(300):
        action = rng.uniform(-1, 1, 2)
        obs, reward, terminated, truncated, info = ours.step(action)
        their_obs, their_reward, *_, their_info = theirs.step(action)
        limited |= ours.data.nefc > 0
        # bit for bit until a hinge touches its limit; then ours cold-starts the solver and gymnasium does not
        np.testing.assert_allclose(ours.data.qpos, theirs.data.qpos, rtol=0, atol=1e-12)
        np.testing.assert_allclose(ours.data.qvel, theirs.data.qvel, rtol=0, atol=1e-12)
        np.testing.assert_allclose(obs, their_obs, rtol=1e-6, atol=1e-7)
        assert reward == pytest.approx(their_reward, rel=0, abs=1e-10)
        assert info.keys() == their_info.keys()
        for key in info:
            assert info[key] == pytest.approx(their_info[key], rel=0, abs=1e-10), key
        assert not terminated and not truncated
    assert limited  # the hinge limits took part


def test_gym_make_truncates_after_1000_steps_never_terminates():
    env = gym.make("xdimlib/Swimmer-v0", num_links=4)
    env.reset(seed=0)
    for t in range(1, EPISODE_STEPS + 1):
        _, _, terminated, truncated, _ = env.step(np.ones(3))
        assert not terminated
        assert truncated == (t == EPISODE_STEPS)


def test_reset_is_deterministic_and_within_the_noise():
    env = SwimmerEnv(5)
    a, _ = env.reset(seed=7)
    np.testing.assert_array_equal(a, env.reset(seed=7)[0])
    assert not np.array_equal(a, env.reset(seed=8)[0])
    for s in range(50):
        env.reset(seed=s)
        assert np.abs(env.data.qpos).max() <= 0.1 and np.abs(env.data.qvel).max() <= 0.1


@pytest.mark.parametrize("n", LINKS)
def test_layout_dims_are_the_models(rng, n):
    env = SwimmerEnv(n)
    layout = env.layout
    assert layout.dim == env.model.nq - 2 + env.model.nv == 2 * n + 2
    assert layout.num_joints == env.model.nu == n - 1
    assert len(layout.names) == layout.dim
    every = np.sort(np.concatenate([layout.joint_dims, layout.common]))
    np.testing.assert_array_equal(every, np.arange(layout.dim))  # each dim is a hinge's or common, once
    env.reset(seed=0)
    env.data.qpos[:], env.data.qvel[:] = random_state(rng, env.model)
    obs, *_ = env.step(np.zeros(n - 1))
    q, v = env.data.qpos, env.data.qvel
    np.testing.assert_array_equal(obs[layout.group("angle")], q[3:].astype(np.float32))
    np.testing.assert_array_equal(obs[layout.group("vel")], v[3:].astype(np.float32))
    np.testing.assert_array_equal(obs[layout.common], np.array([q[2], *v[:3]], np.float32))
    for j in range(1, n):
        assert [layout.names[i] for i in layout.joint(j)] == [f"θ{j}", f"θ̇{j}"]
        assert env.model.joint(f"motor{j}_rot").qposadr[0] == j + 2


def test_state_layout_indices():
    layout = SwimmerLayout(3)
    # Swimmer-v5's 8 dims, in its order
    assert layout.names == ["θ0", "θ1", "θ2", "ẋ0", "ẏ0", "θ̇0", "θ̇1", "θ̇2"]
    np.testing.assert_array_equal(layout.common, [0, 3, 4, 5])
    np.testing.assert_array_equal(layout.group("angle"), [1, 2])
    np.testing.assert_array_equal(layout.group("vel"), [6, 7])
    np.testing.assert_array_equal(layout.joint(2), [2, 7])
    np.testing.assert_array_equal(SwimmerLayout(6).common, [0, 6, 7, 8])
    with pytest.raises(ValueError, match="joint must be in 1..2"):
        layout.joint(3)


def test_common_dims_are_the_fronts_state_in_every_body(rng):
    """The common dims read, in every body, the front's orientation, its origin's velocity and its angular velocity as
    MuJoCo computes them; and the same front state gives the same common dims whatever follows it."""
    qpos0, qvel0 = rng.uniform(-1, 1, 3), rng.normal(0, 1, 3)
    seen = []
    for n in LINKS:
        env = SwimmerEnv(n)
        env.reset(seed=0)
        q, v = random_state(rng, env.model)
        env.data.qpos[:], env.data.qvel[:] = np.concatenate([qpos0, q[3:]]), np.concatenate([qvel0, v[3:]])
        mujoco.mj_forward(env.model, env.data)
        common = observe(env.data.qpos, env.data.qvel)[env.layout.common]
        seen.append(common)
        torso = env.data.body("torso")
        velocity = np.zeros(6)  # [angular, linear] at the torso's frame origin (XBODY, not its COM), world axes
        mujoco.mj_objectVelocity(env.model, env.data, mujoco.mjtObj.mjOBJ_XBODY, torso.id, velocity, 0)
        heading = np.arctan2(torso.xmat[3], torso.xmat[0])
        np.testing.assert_allclose(common, [heading, velocity[3], velocity[4], velocity[2]], rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(np.stack(seen), np.tile(seen[0], (len(seen), 1)))


@pytest.mark.parametrize("n", LINKS)
def test_com_velocity_is_mujocos_centre_of_mass_velocity(rng, n):
    """z_task, from the observation alone, equals MuJoCo's subtree centre-of-mass velocity, also batched."""
    env = SwimmerEnv(n)
    env.reset(seed=0)
    obs, want = [], []
    for _ in range(20):
        env.data.qpos[:], env.data.qvel[:] = random_state(rng, env.model)
        mujoco.mj_forward(env.model, env.data)
        mujoco.mj_subtreeVel(env.model, env.data)
        obs.append(np.concatenate([env.data.qpos[2:], env.data.qvel]))  # the observation, before float32
        want.append(env.data.body("torso").subtree_linvel[:2].copy())
    np.testing.assert_allclose(com_velocity(np.stack(obs), n), np.stack(want), atol=1e-12)
    np.testing.assert_allclose(com_velocity(obs[0], n), want[0], atol=1e-12)


@pytest.mark.parametrize("n", LINKS)
def test_com_position_is_mujocos_centre_of_mass(rng, n):
    """The centre of mass from the front's origin and the observation equals MuJoCo's subtree centre of mass."""
    env = SwimmerEnv(n)
    env.reset(seed=0)
    xy, obs, want = [], [], []
    for _ in range(20):
        env.data.qpos[:], env.data.qvel[:] = random_state(rng, env.model)
        mujoco.mj_forward(env.model, env.data)
        xy.append(env.data.qpos[:2].copy())
        obs.append(np.concatenate([env.data.qpos[2:], env.data.qvel]))
        want.append(env.data.body("torso").subtree_com[:2].copy())
    np.testing.assert_allclose(com_position(np.stack(xy), np.stack(obs), n), np.stack(want), atol=1e-12)


@pytest.mark.parametrize("n", [3, 5])
def test_batched_env_equals_single_envs_bit_for_bit(rng, n):
    """Both step from a cold constraint solver, so they agree exactly, hinge limits and resets included."""
    k, limit = 4, 40
    envs = BatchedSwimmerEnv(k, n, max_episode_steps=limit)
    singles = [gym.make("xdimlib/Swimmer-v0", num_links=n, max_episode_steps=limit) for _ in range(k)]
    obs, info = envs.reset(seed=100)
    for i, env in enumerate(singles):
        o, inf = env.reset(seed=100 + i)
        np.testing.assert_array_equal(obs[i], o)
        assert {key: info[key][i] for key in info} == inf
    limited = False
    for _ in range(3 * limit + 10):
        actions = rng.uniform(-1.2, 1.2, (k, n - 1))  # out-of-range actions are clamped by MuJoCo, charged in full
        obs, rewards, terms, truncs, info = envs.step(actions)
        for i, env in enumerate(singles):
            o, r, te, tr, inf = env.step(actions[i])
            limited |= env.unwrapped.data.nefc > 0
            assert (tr, te, r) == (truncs[i], terms[i], rewards[i])
            assert {key: info[key][i] for key in inf} == inf
            if tr:
                np.testing.assert_array_equal(info["final_obs"][i], o)
                o, _ = env.reset()
            np.testing.assert_array_equal(obs[i], o)
    assert limited


def test_batched_env_over_threads_and_checkpoints(rng):
    """Two physics threads give one thread's states; get_state/set_state resumes bit for bit."""
    one, two = BatchedSwimmerEnv(6, 4), BatchedSwimmerEnv(6, 4, num_threads=2)
    one.reset(seed=1)
    two.reset(seed=1)
    actions = rng.uniform(-1, 1, (60, 6, 3))
    for a in actions[:30]:
        np.testing.assert_array_equal(one.step(a)[0], two.step(a)[0])
    saved = one.get_state()
    first = [one.step(a)[1] for a in actions[30:]]
    one.set_state(saved)
    np.testing.assert_array_equal([one.step(a)[1] for a in actions[30:]], first)


def test_make_vec_gives_batched_env():
    envs = gym.make_vec("xdimlib/Swimmer-v0", num_envs=3, vectorization_mode="vector_entry_point", num_links=4)
    assert isinstance(envs, BatchedSwimmerEnv) and envs.max_episode_steps == EPISODE_STEPS
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, 10) and envs.action_space.shape == (3, 3)


def test_next_step_autoreset_works_with_gymnasiums_vector_wrappers(rng):
    """Next-step mode: the step after a truncation starts the next episode (action ignored, reward and velocities 0);
    the episodes are those of the same-step mode, one step later; gymnasium's vector wrappers accept it."""
    limit = 30
    same = BatchedSwimmerEnv(3, 3, max_episode_steps=limit)
    nxt = BatchedSwimmerEnv(3, 3, max_episode_steps=limit, autoreset_mode="NextStep")
    same.reset(seed=4)
    nxt.reset(seed=4)
    actions = rng.uniform(-1, 1, (limit + 5, 3, 2))
    for t in range(limit):
        o_same, r_same, _, tr_same, info = same.step(actions[t])
        o_next, r_next, _, tr_next, _ = nxt.step(actions[t])
        assert (tr_next == tr_same).all() and np.array_equal(r_same, r_next)
    np.testing.assert_array_equal(o_next, info["final_obs"])
    o_next, r_next, _, tr_next, info_next = nxt.step(actions[limit])  # this action is ignored
    np.testing.assert_array_equal(o_next, o_same)
    np.testing.assert_array_equal(r_next, 0.0)
    np.testing.assert_array_equal(info_next["x_velocity"], 0.0)
    assert not tr_next.any()
    for t in range(limit, limit + 5):
        np.testing.assert_array_equal(same.step(actions[t])[0], nxt.step(actions[t])[0])
    wrapped = gym.wrappers.vector.NormalizeObservation(BatchedSwimmerEnv(4, 3, autoreset_mode="NextStep"))
    wrapped.reset(seed=0)
    assert wrapped.step(np.zeros((4, 2)))[0].shape == (4, 8)


@pytest.mark.parametrize("bad", [2, 7, "3", 3.0])
def test_bad_num_links_is_one_value_error_naming_it(bad):
    message = rf"^num_links must be an integer in 3\.\.6, got {bad!r}$"
    for make in (SwimmerLayout, build_swimmer_spec, SwimmerEnv, lambda n: BatchedSwimmerEnv(2, n),
                 lambda n: gym.make("xdimlib/Swimmer-v0", num_links=n)):
        with pytest.raises(ValueError, match=message):
            make(bad)


def test_refuses_non_finite_actions_before_stepping():
    env = SwimmerEnv(3)
    env.reset(seed=0)
    before = env.data.qpos.copy()
    with pytest.raises(ValueError, match=r"^action contains non-finite values \(nan\) at joint 2$"):
        env.step(np.array([0.5, np.nan]))
    np.testing.assert_array_equal(env.data.qpos, before)
    envs = BatchedSwimmerEnv(3, 4)
    envs.reset(seed=0)
    state = envs.get_state()["state"]
    actions = np.zeros((3, 3), np.float32)
    actions[2, 0] = np.inf
    with pytest.raises(ValueError, match=r"^action contains non-finite values \(inf\) at env 2, joint 1$"):
        envs.step(actions)
    np.testing.assert_array_equal(envs.get_state()["state"], state)


def test_render_rgb_array():
    env = gym.make("xdimlib/Swimmer-v0", num_links=4, render_mode="rgb_array", width=96, height=96)
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape == (96, 96, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # an image with content, not a blank buffer


# --- experts and scoring, through the family-independent trainer ---------------------------------------------


def test_swimmer_score_counts_the_centre_of_mass_forward_distance():
    """evaluate's swimmer score: the return is Swimmer-v5's, and the forward distance is MuJoCo's centre of mass
    moved along x over the episode, stepped here by the single env."""
    policy = random_policy(3, seed=4)
    score = evaluate(policy, 4, episodes=1, family="swimmer")
    env, again = SwimmerEnv(4), random_policy(3, seed=4)
    obs, _ = env.reset(seed=EVAL_SEED)
    mujoco.mj_subtreeVel(env.model, env.data)
    start, total = env.data.body("torso").subtree_com[0], 0.0
    for _ in range(EPISODE_STEPS):
        obs, reward, *_ = env.step(np.clip(again(obs[None])[0], -1, 1))
        total += reward
    mujoco.mj_forward(env.model, env.data)
    assert score.ret == pytest.approx(total, rel=1e-9)
    assert score.forward_distance == pytest.approx(env.data.body("torso").subtree_com[0] - start, abs=1e-6)
    assert score.ret == pytest.approx(score.ret_forward + score.ret_ctrl)


@pytest.mark.slow
def test_swimmer_expert_trains_demonstrates_and_resumes_as_a_reacher_does(tmp_path):
    ppo = dataclasses.replace(SWIMMER_PPO, num_envs=8, num_steps=50, minibatch_size=400, update_epochs=1)
    config = ExpertConfig(joints=4, family="swimmer", total_steps=800, select_every=400, select_episodes=2,
                          eval_episodes=2, ppo=ppo)
    final = train_expert(config, tmp_path / "expert", progress=False)
    assert set(expert_fields("swimmer")) <= set(final) and final["family"] == "swimmer"
    agent = load_expert(tmp_path / "expert")
    assert isinstance(agent, Agent) and agent.log_std.shape == (3,)  # 4 links: 3 hinges
    meta = make_demos(tmp_path / "expert", tmp_path / "demos", episodes=2)
    demos = load_demos(tmp_path / "demos")
    assert demos.obs.shape == (2, EPISODE_STEPS, 10) and demos.layout == SwimmerLayout(4)
    assert meta["family"] == "swimmer" and demos.episode_end[:, -1].all() and not demos.episode_end[:, :-1].any()
    np.testing.assert_array_equal(demos.next_obs[:, :-1], demos.obs[:, 1:])
    # the budget's swimmer expert has its own folder name and PPO; a reacher's config has no family key
    swimmer = expert_config(3, 0, "quick", "swimmer")
    assert swimmer.ppo.gamma == 0.9999 and expert_dir(swimmer, tmp_path).name.startswith("expert-swimmer-l3-s0-")
    assert final["eval_episodes"] == 2 and swimmer.eval_episodes == 10  # the quick budget's held-out swimmer episodes
    assert expert_config(3, 0, "default", "swimmer").eval_episodes == expert_config(3, 0, "quick").eval_episodes == 100
    assert "family" not in expert_config(3, 0, "quick").to_dict()
    with pytest.raises(ValueError, match="joints must be an integer in 3..6, got 2"):
        expert_config(2, 0, "quick", "swimmer")


# --- imitation between swimmers, through the reachers' trainer and methods, unchanged --------------------------


def swimmer_demos(rng, links: int, episodes: int = 2, steps: int = 50) -> SimpleNamespace:
    obs = rng.normal(size=(episodes, steps, SwimmerLayout(links).dim)).astype(np.float32)
    return SimpleNamespace(obs=obs, next_obs=obs.copy(), actions=rng.uniform(-1, 1, (episodes, steps, links - 1)))


def test_state_shaping_inserts_a_straight_resting_hinge_into_the_swimmers_layout(rng):
    """4 → 3 links with on-manifold shaping: TA's 8 dims become SE's 10, hinge 3 (the last) straight and at rest."""
    config = AILConfig(method="gail+shaping", family="swimmer", expert_joints=4, agent_joints=3, insert_slot=3,
                       insert_value="on-manifold", steps=800, ppo=SMALL_PPO)
    trainer = AILTrainer(config, {4: swimmer_demos(rng, 4)})
    ta = trainer.ta.collect()
    s = trainer.disc.extractor.prepare(ta.obs, "ta", ta.episode).numpy()
    L, M = SwimmerLayout(4), SwimmerLayout(3)
    assert ta.obs.shape[-1] == 8 and s.shape[-1] == 10
    np.testing.assert_array_equal(s[..., L.joint(3)], 0.0)
    np.testing.assert_array_equal(s[..., L.common], ta.obs[..., M.common])
    np.testing.assert_array_equal(s[..., L.joint_dims[[0, 1, 3, 4]]], ta.obs[..., M.joint_dims])


def test_a_larger_swimmer_read_at_its_base_is_the_smaller_ones_layout(rng):
    """``base_joints``: a 6-link state read as a 4-link swimmer keeps the front and hinges 1–3, in its order."""
    obs = rng.normal(size=(5, SwimmerLayout(6).dim))
    base = obs[:, SwimmerLayout(6).base_joints(4)]
    names = np.array(SwimmerLayout(6).names)[SwimmerLayout(6).base_joints(4)]
    assert base.shape == (5, SwimmerLayout(4).dim) and list(names) == SwimmerLayout(4).names


def test_the_several_experts_gate_reads_the_other_swimmers():
    config = AILConfig(method="gail+experts-stepwise-gate", family="swimmer", expert_joints=4, agent_joints=3,
                       negatives="sa+ta", insert_value="on-manifold")
    assert config.source_joints == (4, 6, 5)  # SE's, then the largest as its second expert, then the rest
    with pytest.raises(ValueError, match="expert_joints must be an integer in 3..6, got 2"):
        AILConfig(method="gail+shaping", family="swimmer", expert_joints=2, agent_joints=2).validate()
    with pytest.raises(ValueError, match="family must be one of reacher, swimmer, got 'ant'"):
        AILConfig(family="ant").validate()


@pytest.mark.slow
def test_a_swimmer_imitation_run_is_scored_by_the_swimmers_outcome(rng, tmp_path):
    """A run of the pipeline's kind end to end on synthetic demonstrations: TA's curve points and final score are
    the swimmer's (its return and the centre of mass's forward distance), and its checkpoint holds TA's policy."""
    config = AILConfig(method="gail+common", family="swimmer", expert_joints=5, agent_joints=3, negatives="ta",
                       steps=1600, curve_points=2, curve_episodes=1, eval_episodes=2, ppo=SMALL_PPO)
    trainer = AILTrainer(config, {5: swimmer_demos(rng, 5)})
    assert trainer.eval_columns == ("ta_eval_return", "ta_eval_forward_distance")
    row = trainer.iterate()
    assert "ta_final_x_position" in row and "ta_final_distance" not in row
    assert set(trainer.evaluate()) == set(trainer.eval_columns)
    final, artefacts = trainer.finish(tmp_path)
    assert {"ta_ret", "ta_forward_distance", "ta_ret_forward", "sa_ret"} <= set(final) and np.isnan(final["sa_ret"])
    assert final["ta_episodes"] == 2  # the config's held-out episodes
    assert artefacts == ["final.pt"] and (tmp_path / "final.pt").exists()


def test_the_swimmers_grid_runs_the_frozen_methods_with_their_reacher_settings():
    from xdimlib.pipeline import grids

    configs = grids.swimmer_configs("default", 2)
    frozen = {(c.method, c.negatives, c.insert_value) for c in configs if c.method not in ("airl+shaping", "gail+shaping")}
    assert frozen == {(m, f.get("negatives", "sa"), f.get("insert_value", 0.0)) for m, f in grids.CONFIRM_ROWS}
    assert {(c.expert_joints, c.agent_joints) for c in configs} == set(grids.SWIMMER_JOINTS)
    assert {c.family for c in configs} == {"swimmer"} and {c.seed for c in configs} == {0, 1}
    assert all(c.ppo.gamma == 0.9999 and c.steps == 1_000_000 for c in configs)
    assert {c.ppo.num_steps for c in configs if c.method == "gwil+raw"} == {1000}  # GWIL rewards whole episodes
    assert len(configs) == 2 * (2 * len(grids.SWIMMER_PAPER_ROWS) + len(grids.CONFIRM_ROWS)) * len(grids.SWIMMER_JOINTS)


def test_the_swimmers_table_scores_forward_distance_against_the_experts(tmp_path):
    import pandas as pd

    from xdimlib.reports import check, tables

    refs = {3: {"expert": 150.0, "random": 0.5, "zero": -5.0, "expert_forward_distance": 6.0,
                "random_forward_distance": 0.03, "zero_forward_distance": -0.2}}
    runs = pd.DataFrame([{"method": "gail+common", "negatives": "ta", "insert_value": 0.0, "action_prior": 1.0,
                          "expert_joints": 4, "agent_joints": 3, "seed": s, "ta_ret": r, "ratio_random": (r - 0.5) / 149.5,
                          "ratio_zero": (r + 5) / 155, "ta_forward_distance": d, "cost_env_steps": 3_000_000}
                         for s, (r, d) in enumerate(((70.0, 3.0), (80.0, 3.0)))])
    table = tables.swimmer_rows(runs, refs)
    assert list(table["method"])[:3] == ["Expert (PPO, true reward), 3 links", "Random agent, 3 links",
                                         "Zero action (do nothing), 3 links"]
    row = table.iloc[-1]
    assert row["seeds"] == 2 and row["pair"] == "4 → 3" and row["setting"] == "told"
    assert row["forward distance"] == "3.00 ± 0.00" and row["of the expert's %"] == "50 ± 0"
    assert row["r_z %"].startswith(f"{100 * (75 + 5) / 155:.1f} ± ")
    tables.write_frame(table, tmp_path, "swimmer", "swimmer/01_swimmers", "quick", "t")
    assert check.check_swimmer(tmp_path) == [f"missing {tmp_path / 'swimmer_experts.csv'}"]
    tables.write_frame(pd.DataFrame({"links": [3, 4, 5, 6]}), tmp_path, "swimmer_experts", "swimmer/01_swimmers",
                       "quick", "t")
    problems = check.check_swimmer(tmp_path)
    assert problems[0] == f"{tmp_path / 'swimmer.csv'} has 4 rows, expected 19"  # the grid's rows are missing
    assert problems[1:] == [f"missing or empty {tmp_path / name}" for name in check.SWIMMER_FIGURES]


def test_the_family_registry_names_what_its_modules_hold():
    """Every family's sizes are exactly what its layout accepts, its episode length its env's, its gymnasium id
    registered with its entry points."""
    from xdimlib.sim.families import FAMILIES, get_family

    for family in FAMILIES.values():
        for size in family.sizes:
            assert family.check_size(size) == size and family.make_layout(size).dim > 0
        for outside in (family.sizes[0] - 1, family.sizes[-1] + 1):
            with pytest.raises(ValueError, match=f"{family.unit} must be an integer in"):
                family.check_size(outside)
        envs = family.make_batched(2, family.sizes[0])
        assert envs.max_episode_steps == family.episode_steps == gym.spec(family.env_id).max_episode_steps
        assert gym.spec(family.env_id).entry_point == family.entry_points()[0]
    with pytest.raises(ValueError, match="family must be one of reacher, swimmer, got 'ant'"):
        get_family("ant")


@pytest.mark.slow
def test_xdim_evaluate_reads_a_swimmer_expert(tmp_path, capsys):
    from xdimlib import cli
    from xdimlib.pipeline.runs import get_expert

    ppo = dataclasses.replace(SWIMMER_PPO, num_envs=4, num_steps=100, minibatch_size=400, update_epochs=1)
    config = ExpertConfig(joints=4, family="swimmer", total_steps=400, select_every=400, select_episodes=1,
                          eval_episodes=2, ppo=ppo)
    folder, _ = get_expert(config, tmp_path, progress=False)
    assert cli.main(["evaluate", str(folder), "--episodes", "2"]) == 0
    assert "expert, 4 links, 2 held-out episodes: return" in capsys.readouterr().out
