import os

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import xdimlib  # noqa: F401  (registers xdimlib/Reacher-v0)
from xdimlib.sim.envs import (
    EPISODE_STEPS,
    BatchedReacherEnv,
    ReacherEnv,
    StateLayout,
    build_spec,
    fingertip_xy,
    observe,
)


@pytest.mark.parametrize("n", range(2, 7))
def test_check_env_every_joint_count(n):
    env = gym.make("xdimlib/Reacher-v0", num_joints=n)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (3 * n + 6,)
    assert env.action_space.shape == (n,)


@pytest.mark.parametrize("n", [2, 3, 6])
def test_model_built_in_code(n):
    model = build_spec(n).compile()
    assert model.njnt == n + 2 and model.nu == n
    assert model.opt.timestep == 0.01
    np.testing.assert_allclose(model.actuator_gear[:, 0], 200.0)
    np.testing.assert_allclose(model.actuator_ctrlrange, np.tile([-1.0, 1.0], (n, 1)))
    # every body has the same reach: fingertip at full stretch is 0.21 from the base
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(data.body("fingertip").xpos, [0.21, 0.0, 0.01], atol=1e-12)


def test_fingertip_kinematics_match_mujoco(rng):
    env = ReacherEnv(5)
    env.reset(seed=1)
    for _ in range(7):
        env.step(rng.uniform(-1, 1, 5))
    mujoco.mj_kinematics(env.model, env.data)
    np.testing.assert_allclose(fingertip_xy(env.data.qpos, 5), env.data.body("fingertip").xpos[:2], atol=1e-12)
    obs, _, _, _, info = env.step(np.zeros(5))
    layout = env.layout
    mujoco.mj_kinematics(env.model, env.data)
    np.testing.assert_allclose(obs[layout.fingertip], env.data.body("fingertip").xpos, atol=1e-6)
    np.testing.assert_allclose(obs[layout.target], env.data.body("target").xpos, atol=1e-6)
    np.testing.assert_allclose(info["distance"], np.linalg.norm(obs[layout.fingertip] - obs[layout.target]), atol=1e-6)


def test_two_joints_behave_like_gymnasium_reacher_v5(rng):
    ours = ReacherEnv(2)
    theirs = gym.make("Reacher-v5").unwrapped
    ours.reset(seed=3)
    theirs.reset(seed=3)
    # the same state: start ours from gymnasium's
    ours.data.qpos[:], ours.data.qvel[:] = theirs.data.qpos, theirs.data.qvel
    np.testing.assert_allclose(theirs.data.qpos[:2], ours.data.qpos[:2])
    for _ in range(EPISODE_STEPS):
        action = rng.uniform(-1, 1, 2)
        obs, reward, _, _, info = ours.step(action)
        _, their_reward, _, _, their_info = theirs.step(action)
        mujoco.mj_kinematics(theirs.model, theirs.data)  # gymnasium's body positions lag one substep
        np.testing.assert_allclose(obs[ours.layout.fingertip], theirs.data.body("fingertip").xpos, atol=1e-9)
        np.testing.assert_allclose(ours.data.qpos, theirs.data.qpos, atol=1e-9)
        assert info["reward_ctrl"] == pytest.approx(their_info["reward_ctrl"])


def test_observation_layout_is_eq12():
    env = ReacherEnv(3)
    obs, _ = env.reset(seed=0)
    theta, vel = env.data.qpos[:3], env.data.qvel[:3]
    np.testing.assert_allclose(obs[:9], np.concatenate([np.cos(theta), np.sin(theta), vel]), atol=1e-6)
    assert StateLayout(3).names == ["cos θ1", "cos θ2", "cos θ3", "sin θ1", "sin θ2", "sin θ3",
                                    "θ̇1", "θ̇2", "θ̇3", "x_f", "y_f", "z_f", "x_t", "y_t", "z_t"]


def test_state_layout_indices():
    layout = StateLayout(3)
    assert layout.dim == 15
    np.testing.assert_array_equal(layout.joint(2), [1, 4, 7])
    np.testing.assert_array_equal(layout.group("vel"), [6, 7, 8])
    np.testing.assert_array_equal(layout.common, np.arange(9, 15))
    np.testing.assert_array_equal(layout.first_joints(2), [0, 3, 6, 1, 4, 7, 12, 13, 14])
    np.testing.assert_array_equal(layout.base_joints(2), [0, 1, 3, 4, 6, 7, 9, 10, 11, 12, 13, 14])
    four = StateLayout(4)
    assert [four.names[i] for i in four.base_joints(3)] == layout.names
    with pytest.raises(ValueError, match="joint must be in 1..3"):
        layout.joint(4)
    with pytest.raises(ValueError, match="num_joints"):
        StateLayout(7)


def test_reward_is_gymnasium_reachers():
    env = ReacherEnv(3)
    env.reset(seed=0)
    action = np.array([0.5, -0.2, 0.1])
    obs, reward, terminated, truncated, info = env.step(action)
    assert info["reward_ctrl"] == pytest.approx(-np.sum(action**2))
    assert info["reward_dist"] == pytest.approx(-info["distance"])
    assert reward == pytest.approx(info["reward_dist"] + info["reward_ctrl"])
    assert not terminated and not truncated


@pytest.mark.parametrize("limit", [None, 100])
def test_gym_make_truncates_after_50_steps_or_the_limit_asked_never_terminates(limit):
    env = gym.make("xdimlib/Reacher-v0", num_joints=2, **({} if limit is None else {"max_episode_steps": limit}))
    env.reset(seed=0)
    last = limit or EPISODE_STEPS
    for t in range(1, last + 1):
        _, _, terminated, truncated, _ = env.step(np.ones(2))
        assert not terminated
        assert truncated == (t == last)


def test_reset_is_deterministic_and_targets_in_disk():
    env = ReacherEnv(4)
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    np.testing.assert_array_equal(a, b)
    layout = env.layout
    for s in range(200):
        obs, _ = env.reset(seed=s)
        assert np.linalg.norm(obs[layout.target][:2]) < 0.2
        assert np.all(np.abs(np.arccos(np.clip(obs[layout.group("cos")], -1, 1))) <= 0.1 + 1e-6)


def test_same_seed_same_targets_for_every_body():
    targets = {}
    for n in (2, 3, 5):
        envs = BatchedReacherEnv(4, n)
        layout = StateLayout(n)
        obs, _ = envs.reset(seed=9)
        seen = [obs[:, layout.target]]
        for _ in range(EPISODE_STEPS):
            obs, *_ = envs.step(np.zeros((4, n)))
        seen.append(obs[:, layout.target])  # the second episode, after autoreset
        targets[n] = np.stack(seen)
    np.testing.assert_array_equal(targets[2], targets[3])
    np.testing.assert_array_equal(targets[2], targets[5])
    single = ReacherEnv(3)
    obs, _ = single.reset(seed=10)
    np.testing.assert_array_equal(obs[single.layout.target], targets[3][0, 1])


def test_make_vec_gives_batched_env():
    envs = gym.make_vec("xdimlib/Reacher-v0", num_envs=8, vectorization_mode="vector_entry_point", num_joints=3)
    assert isinstance(envs, BatchedReacherEnv) and envs.max_episode_steps == EPISODE_STEPS
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (8, 15)
    short = gym.make_vec("xdimlib/Reacher-v0", num_envs=2, vectorization_mode="vector_entry_point", num_joints=2,
                         max_episode_steps=3)
    short.reset(seed=0)
    assert [bool(short.step(np.zeros((2, 2)))[3].all()) for _ in range(3)] == [False, False, True]


@pytest.mark.parametrize("n", range(2, 7))
def test_single_env_observation_is_observe_bit_for_bit(rng, n):
    """The single env writes its observation with its own small-array code; it must equal eq. (12)'s
    batched :func:`observe` exactly, far outside the states an episode reaches too."""
    env = ReacherEnv(n)
    env.reset(seed=0)
    for _ in range(300):
        env.data.qpos[:] = rng.uniform(-4, 4, env.model.nq)
        env.data.qvel[:] = rng.normal(0, 3, env.model.nv)
        obs, dist = env._obs()
        want, want_dist = observe(env.data.qpos, env.data.qvel, n)
        np.testing.assert_array_equal(obs, want)
        assert dist == float(want_dist)
    action = rng.uniform(-1, 1, n)
    _, reward, _, _, info = env.step(action)
    assert info["reward_ctrl"] == -float(np.square(action).sum())
    assert reward == info["reward_dist"] + info["reward_ctrl"] == -info["distance"] + info["reward_ctrl"]


@pytest.mark.parametrize("num_threads", [1, 2])
def test_batched_env_equals_single_envs(rng, num_threads):
    k, n = 5, 3
    envs = BatchedReacherEnv(k, n, num_threads=num_threads)
    singles = [gym.make("xdimlib/Reacher-v0", num_joints=n) for _ in range(k)]
    obs, _ = envs.reset(seed=100)
    np.testing.assert_array_equal(obs, np.stack([s.reset(seed=100 + i)[0] for i, s in enumerate(singles)]))
    for t in range(2 * EPISODE_STEPS + 10):
        actions = rng.uniform(-1.2, 1.2, (k, n))  # out-of-range actions are clamped by MuJoCo, charged in full
        obs, rewards, terms, truncs, info = envs.step(actions)
        for i, env in enumerate(singles):
            o, r, te, tr, inf = env.step(actions[i])
            assert tr == truncs[i] and te == terms[i]
            assert r == pytest.approx(rewards[i], abs=1e-12)
            assert inf["distance"] == pytest.approx(info["distance"][i], abs=1e-12)
            if tr:
                np.testing.assert_allclose(info["final_obs"][i], o, atol=1e-7)
                o, _ = env.reset()
            np.testing.assert_allclose(obs[i], o, atol=1e-7)


def test_batched_env_rejects_bad_arguments():
    with pytest.raises(ValueError, match="num_envs"):
        BatchedReacherEnv(0, 2)
    with pytest.raises(ValueError, match="num_joints"):
        BatchedReacherEnv(4, 1)
    envs = BatchedReacherEnv(2, 2)
    with pytest.raises(ValueError, match="seed list"):
        envs.reset(seed=[1, 2, 3])


def _can_render() -> str | None:
    try:
        env = ReacherEnv(2, render_mode="rgb_array", width=64, height=64)
        env.reset(seed=0)
        env.render()
        env.close()
    except Exception as err:  # no GL library on this machine
        return f"offscreen rendering unavailable (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {err}"
    return None


def test_render_rgb_array():
    reason = _can_render()
    if reason:
        pytest.skip(reason)
    env = gym.make("xdimlib/Reacher-v0", num_joints=3, render_mode="rgb_array", width=96, height=96)
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape == (96, 96, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # an image with content, not a blank buffer


@pytest.mark.parametrize("bad, kinds", [(np.nan, "nan"), (np.inf, "inf"), (-np.inf, "-inf")])
def test_single_env_refuses_a_non_finite_action_naming_the_joint(bad, kinds):
    env = ReacherEnv(3)
    env.reset(seed=0)
    before = env.data.qpos.copy()
    action = np.array([0.5, bad, 0.0])
    with pytest.raises(ValueError, match=rf"^action contains non-finite values \({kinds}\) at joint 2$"):
        env.step(action)
    np.testing.assert_array_equal(env.data.qpos, before)  # refused before MuJoCo stepped
    _, reward, *_ = env.step(np.array([0.5, -0.2, 0.0]))  # a finite action still steps
    assert np.isfinite(reward) and not np.array_equal(env.data.qpos, before)


def test_batched_env_refuses_non_finite_actions_naming_env_joint_and_count():
    envs = BatchedReacherEnv(8, 2)
    envs.reset(seed=0)
    state = envs.get_state()["state"]
    actions = np.zeros((8, 2), np.float32)  # float32, as PPO hands them over
    actions[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"^action contains non-finite values \(nan\) at env 3, joint 2$"):
        envs.step(actions)
    actions[5, 0], actions[6, 1] = np.inf, -np.inf
    with pytest.raises(ValueError, match=r"^action contains non-finite values \(nan, inf, -inf\) at env 3, "
                                         r"joint 2 and 2 more entries$"):
        envs.step(actions)
    actions[3, 1] = 0.0
    with pytest.raises(ValueError, match=r"\(inf, -inf\) at env 5, joint 1 and 1 more entries$"):
        envs.step(actions)
    np.testing.assert_array_equal(envs.get_state()["state"], state)  # nothing stepped
    _, rewards, *_ = envs.step(np.full((8, 2), 0.3))
    assert np.isfinite(rewards).all() and not np.array_equal(envs.get_state()["state"], state)


def test_next_step_autoreset_works_with_gymnasiums_vector_wrappers(rng):
    """Next-step mode: the step after a truncation starts the next episode (action ignored, reward 0); the
    episodes are those of the same-step mode, one step later; gymnasium's vector wrappers accept it."""
    same, nxt = BatchedReacherEnv(3, 2), BatchedReacherEnv(3, 2, autoreset_mode="NextStep")
    o_same, _ = same.reset(seed=4)
    o_next, _ = nxt.reset(seed=4)
    actions = rng.uniform(-1, 1, (EPISODE_STEPS + 5, 3, 2))
    for t in range(EPISODE_STEPS):
        o_same, r_same, _, tr_same, info = same.step(actions[t])
        o_next, r_next, _, tr_next, _ = nxt.step(actions[t])
        assert (tr_next == tr_same).all() and np.array_equal(r_same, r_next)
    np.testing.assert_array_equal(o_next, info["final_obs"])  # the last observation itself
    o_next, r_next, _, tr_next, _ = nxt.step(actions[EPISODE_STEPS])  # this action is ignored
    np.testing.assert_array_equal(o_next, o_same)
    np.testing.assert_array_equal(r_next, 0.0)
    assert not tr_next.any()
    for t in range(EPISODE_STEPS, EPISODE_STEPS + 5):
        np.testing.assert_array_equal(same.step(actions[t])[0], nxt.step(actions[t])[0])
    wrapped = gym.wrappers.vector.NormalizeObservation(BatchedReacherEnv(4, 2, autoreset_mode="NextStep"))
    wrapped.reset(seed=0)
    assert wrapped.step(np.zeros((4, 2)))[0].shape == (4, 12)
    with pytest.raises(ValueError, match="autoreset_mode must be one of SameStep, NextStep"):
        BatchedReacherEnv(2, 2, autoreset_mode="Disabled")
