import numpy as np
import pytest
import torch

from xdimlib.learn.ppo import PPO, PPOConfig, episode_sums, gae, gaussian_log_prob
from xdimlib.sim.envs import EPISODE_STEPS, BatchedReacherEnv

TINY = PPOConfig(num_envs=8, num_steps=50, minibatch_size=200, update_epochs=2)


def test_gae_analytic_constant_value_reward_at_end():
    T, K, gamma, lam, c = 10, 3, 0.9, 0.8, 0.5
    rewards = np.zeros((T, K))
    rewards[-1] = 1.0
    values = np.full((T, K), c)
    next_values = np.full((T, K), c)
    terminated = np.zeros((T, K))
    terminated[-1] = 1.0
    adv, ret = gae(rewards, values, next_values, terminated, terminated, gamma, lam)
    t = np.arange(T)
    gl = gamma * lam
    expected = gl ** (T - 1 - t) * (1 - c) + c * (gamma - 1) * (1 - gl ** (T - 1 - t)) / (1 - gl)
    np.testing.assert_allclose(adv, np.tile(expected[:, None], (1, K)), rtol=1e-12)
    np.testing.assert_allclose(ret, adv + values)


def _reference_gae(rewards, values, next_values, terminated, ends, gamma, lam):
    T, K = rewards.shape
    adv = np.zeros((T, K))
    for k in range(K):
        last = 0.0
        for t in reversed(range(T)):
            delta = rewards[t, k] + gamma * next_values[t, k] * (1 - terminated[t, k]) - values[t, k]
            last = delta + gamma * lam * (1 - ends[t, k]) * last
            adv[t, k] = last
    return adv


def test_gae_matches_reference_loop(rng):
    T, K = 37, 5
    rewards, values, next_values = rng.normal(size=(T, K)), rng.normal(size=(T, K)), rng.normal(size=(T, K))
    terminated = (rng.uniform(size=(T, K)) < 0.05).astype(float)
    truncated = (rng.uniform(size=(T, K)) < 0.1).astype(float)
    ends = np.maximum(terminated, truncated)
    adv, _ = gae(rewards, values, next_values, terminated, ends, 0.995, 0.97)
    np.testing.assert_allclose(adv, _reference_gae(rewards, values, next_values, terminated, ends, 0.995, 0.97),
                               rtol=1e-12, atol=1e-12)


def test_truncation_bootstraps_the_final_value():
    rewards, values = np.array([[1.0]]), np.array([[0.2]])
    final_value = np.array([[3.0]])
    ends = np.array([[1.0]])
    truncated_adv, _ = gae(rewards, values, final_value, np.zeros((1, 1)), ends, 0.99, 0.95)
    terminal_adv, _ = gae(rewards, values, final_value, ends, ends, 0.99, 0.95)
    assert truncated_adv[0, 0] == pytest.approx(1.0 + 0.99 * 3.0 - 0.2)
    assert terminal_adv[0, 0] == pytest.approx(1.0 - 0.2)


def test_gaussian_log_prob_matches_torch_normal(rng):
    mean, log_std = torch.randn(6, 3), torch.randn(3) * 0.3
    a = torch.randn(6, 3)
    expected = torch.distributions.Normal(mean, log_std.exp()).log_prob(a).sum(-1)
    torch.testing.assert_close(gaussian_log_prob(mean, log_std, a), expected)


def test_collect_stores_final_obs_at_truncation_and_true_rewards():
    envs = BatchedReacherEnv(TINY.num_envs, 3)
    ppo = PPO(envs, TINY, seed=0, total_steps=10_000)
    rollout = ppo.collect()
    assert rollout.obs.shape == (50, 8, 15) and rollout.actions.shape == (50, 8, 3)
    assert rollout.episode_end[-1].all() and not rollout.episode_end[:-1].any()
    assert not rollout.terminated.any()
    np.testing.assert_array_equal(rollout.next_obs[:-1], rollout.obs[1:])
    # the next rollout starts from freshly reset arms, not from the final states
    assert not np.allclose(ppo.collect().obs[0], rollout.next_obs[-1])
    # the log-probs stored are those of the acting policy
    lp = ppo.log_prob_of(rollout.obs.reshape(-1, 15), rollout.actions.reshape(-1, 3)).reshape(50, 8)
    np.testing.assert_allclose(lp, rollout.log_probs, atol=1e-4)
    assert len(rollout.episode_returns()) == 8


def test_episode_sums():
    values = np.arange(12.0).reshape(6, 2)
    ends = np.zeros((6, 2))
    ends[2, 0] = ends[5, 0] = ends[5, 1] = 1
    np.testing.assert_allclose(sorted(episode_sums(values, ends)), sorted([0 + 2 + 4, 6 + 8 + 10, 1 + 3 + 5 + 7 + 9 + 11]))


def test_update_changes_policy_and_rejects_bad_rewards():
    ppo = PPO(BatchedReacherEnv(8, 2), TINY, seed=1, total_steps=10_000)
    rollout = ppo.collect()
    before = [p.detach().clone() for p in ppo.agent.parameters()]
    stats = ppo.update(rollout, rollout.env_rewards)
    assert any(not torch.equal(a, b) for a, b in zip(before, ppo.agent.parameters()))
    assert {"pg_loss", "v_loss", "clip_frac"} <= set(stats)
    with pytest.raises(ValueError, match="rewards has shape"):
        ppo.update(rollout, rollout.env_rewards[:10])
    bad = rollout.env_rewards.copy()
    bad[3, 2] = np.nan
    with pytest.raises(FloatingPointError, match="non-finite rewards"):
        ppo.update(rollout, bad)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_non_finite_policy_output_stops_collection_naming_it(bad):
    """PPO clips its actions, but the check sees what the policy produced: NaN and ±inf alike."""
    ppo = PPO(BatchedReacherEnv(8, 2), TINY, seed=1, total_steps=10_000)
    with torch.no_grad():
        ppo.agent.actor.layers[-1].bias[1] = bad
    state = ppo.envs.get_state()["state"]
    kind = "nan" if np.isnan(bad) else "inf"
    with pytest.raises(ValueError, match=rf"non-finite values \({kind}\) at env 0, joint 2 and 7 more entries"):
        ppo.collect()
    np.testing.assert_array_equal(ppo.envs.get_state()["state"], state)


@pytest.mark.slow
def test_learns_from_the_rewards_it_is_given():
    """PPO optimises the caller's reward: rewarded with the control cost alone, it learns to stop moving.

    (Expert quality on the true reward is measured by ``xdim train-expert``: it takes 1.5M steps.)"""
    config = PPOConfig(num_envs=16, minibatch_size=800)
    ppo = PPO(BatchedReacherEnv(16, 2), config, seed=0, total_steps=10**6)
    costs = []
    for _ in range(80):
        rollout = ppo.collect()
        costs.append(rollout.reward_ctrl.sum(0).mean())
        ppo.update(rollout, rollout.reward_ctrl)
    assert np.mean(costs[-5:]) > 0.7 * np.mean(costs[:5])  # at least 30% less effort (costs are negative)
    assert ppo.agent.log_std.exp().mean() < np.exp(PPOConfig().init_log_std)


def test_seeded_runs_are_deterministic():
    def run():
        ppo = PPO(BatchedReacherEnv(8, 2), TINY, seed=3, total_steps=10_000)
        for _ in range(2):
            rollout = ppo.collect()
            ppo.update(rollout, rollout.env_rewards)
        return torch.cat([p.detach().flatten() for p in ppo.agent.parameters()])
    torch.testing.assert_close(run(), run(), rtol=0, atol=0)


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match="PPOConfig.minibatch_size=5000 exceeds"):
        PPOConfig(minibatch_size=5000).validate()
    with pytest.raises(ValueError, match="PPOConfig.gamma"):
        PPOConfig(gamma=1.5).validate()
    with pytest.raises(ValueError, match="envs has 4 arms but PPOConfig.num_envs=8"):
        PPO(BatchedReacherEnv(4, 2), TINY, seed=0, total_steps=100)
    assert EPISODE_STEPS == 50
