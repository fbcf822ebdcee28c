import dataclasses

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from xdimlib import experiments
from xdimlib.ail import (AILConfig, AILTrainer, Discriminator, airl_logit, cca, grad_reverse, mmd2,
                         parse_method)
from xdimlib.envs import StateLayout
from xdimlib.experiments import Budget, imitation_dir, load_curves, load_results, run_imitation
from xdimlib.ppo import PPOConfig
from xdimlib.storage import read_json, read_metrics

SMALL_PPO = PPOConfig(num_envs=8, minibatch_size=400, update_epochs=1)
TABLE1 = ["gail+cca", "airl+cca", "airl+ae", "gail+shaping", "airl+shaping", "gail+shaping+dann",
          "gail+shaping+mmd", "airl+shaping+dann", "airl+shaping+mmd", "gail+common", "airl+common"]


def test_gradient_reversal_flips_sign_keeps_value():
    x = torch.randn(5, 3, requires_grad=True)
    y = grad_reverse(x, 1.0)
    torch.testing.assert_close(y, x)
    (y * torch.arange(3.0)).sum().backward()
    torch.testing.assert_close(x.grad, -torch.arange(3.0).expand(5, 3))
    x.grad = None
    (grad_reverse(x, 0.5) * 2).sum().backward()
    torch.testing.assert_close(x.grad, torch.full((5, 3), -1.0))


def test_mmd_zero_for_identical_and_grows_with_shift():
    g = torch.Generator().manual_seed(0)
    x = torch.randn(300, 4, generator=g)
    assert mmd2(x, x).item() == pytest.approx(0.0, abs=1e-6)
    shifts = [mmd2(x, x + s).item() for s in (0.1, 0.5, 1.0, 2.0)]
    assert all(a < b for a, b in zip(shifts, shifts[1:])) and shifts[0] > 0


def test_cca_recovers_a_planted_direction(rng):
    n = 4000
    latent = rng.normal(size=n)
    x = rng.normal(size=(n, 5))
    y = rng.normal(size=(n, 3))
    x[:, 2] += 3 * latent
    y[:, 0] -= 3 * latent
    wx, wy, corr = cca(x, y, k=2)
    assert corr[0] > 0.85 and corr[1] < 0.1
    dx, dy = wx[:, 0] / np.linalg.norm(wx[:, 0]), wy[:, 0] / np.linalg.norm(wy[:, 0])
    assert abs(dx[2]) > 0.95 and abs(dy[0]) > 0.95


def test_airl_logit_is_f_minus_log_pi():
    r, v, v2, lp = torch.tensor([1.0]), torch.tensor([0.5]), torch.tensor([2.0]), torch.tensor([-1.5])
    f = r + 0.9 * v2 - v
    torch.testing.assert_close(airl_logit(r, v, v2, lp, 0.9), f - lp)
    d = torch.exp(f) / (torch.exp(f) + torch.exp(lp))  # eq. (3) with π(a|s) = exp(log π)
    torch.testing.assert_close(torch.sigmoid(airl_logit(r, v, v2, lp, 0.9)), d)


def test_discriminator_uses_eq4_with_its_own_networks(rng):
    config = AILConfig(method="airl+shaping")
    demos = rng.normal(size=(100, 15)).astype(np.float32)
    disc = Discriminator(config, demos)
    s, s2, lp = torch.randn(7, 15), torch.randn(7, 15), torch.randn(7)
    z, z2 = disc.features(s, True), disc.features(s2, True)
    expected = disc.r_phi(z).squeeze(-1) + config.ppo.gamma * disc.v_psi(z2).squeeze(-1) - disc.v_psi(z).squeeze(-1) - lp
    torch.testing.assert_close(disc.logits(s, s2, lp), expected)
    # AIRL rewards the target agent with r_φ of the state it reached
    torch.testing.assert_close(disc.reward(s, s2, lp, True, target=True), disc.r_phi(z2).squeeze(-1))
    torch.testing.assert_close(disc.reward(s, s2, lp, True, target=False), F.softplus(expected))


@pytest.mark.parametrize("method", ["gail+shaping", "airl+shaping", "gail+common"])
def test_discriminator_loss_falls_on_separable_data(rng, method):
    config = AILConfig(method=method)
    expert = rng.normal(size=(512, 15)).astype(np.float32)
    expert[:, StateLayout(3).fingertip[0]] += 4.0  # experts sit further along x_f
    agent = rng.normal(size=(512, 15)).astype(np.float32)
    disc = Discriminator(config, expert)
    xe, xa, zero = torch.as_tensor(expert), torch.as_tensor(agent), torch.zeros(512)

    def loss():
        return (F.binary_cross_entropy_with_logits(disc.logits(xe, xe, zero), torch.ones(512))
                + F.binary_cross_entropy_with_logits(disc.logits(xa, xa, zero), torch.zeros(512)))

    first = loss().item()
    for _ in range(200):
        disc.optimizer.zero_grad()
        l = loss()
        l.backward()
        disc.optimizer.step()
    assert l.item() < 0.5 * first


def test_attention_vector_is_softmax_and_learnable(rng):
    config = AILConfig(method="gail+shaping", attention=True)
    disc = Discriminator(config, rng.normal(size=(50, 15)).astype(np.float32))
    w = disc.attention_weights()
    assert w.shape == (15,) and w.sum() == pytest.approx(1.0) and np.allclose(w, 1 / 15)
    disc.logits(torch.randn(4, 15), torch.randn(4, 15), torch.zeros(4)).sum().backward()
    assert disc.attention.grad is not None and disc.attention.grad.abs().sum() > 0


def _demos(rng, joints=3, episodes=4):
    d = StateLayout(joints).dim
    obs = rng.normal(size=(episodes, 50, d)).astype(np.float32)
    return obs, obs.copy(), rng.uniform(-1, 1, size=(episodes, 50, joints)).astype(np.float32)


def test_shaping_is_applied_to_target_states_only(rng):
    config = AILConfig(method="gail+shaping", insert_slot=3, insert_value=0.25, steps=800, ppo=SMALL_PPO)
    trainer = AILTrainer(config, *_demos(rng))
    ta = trainer.ta.collect()
    s, s_next, source = trainer._ta_inputs(ta)
    assert source and s.shape == (50, 8, 15)
    layout = StateLayout(3)
    np.testing.assert_array_equal(s[..., layout.joint(3)].numpy(), 0.25)
    np.testing.assert_array_equal(s[..., layout.common].numpy(), ta.obs[..., StateLayout(2).common])
    sa = trainer.sa.collect()
    assert sa.obs.shape[-1] == 15 and not np.all(sa.obs[..., layout.joint(3)] == 0.25)


def test_invalid_configs_fail_before_training():
    with pytest.raises(ValueError, match="unknown method 'gail\\+magic'"):
        AILConfig(method="gail+magic").validate()
    with pytest.raises(ValueError, match="unknown method 'airl\\+cca\\+dann'"):
        parse_method("airl+cca+dann")
    with pytest.raises(ValueError, match="agent_joints=4 must not exceed expert_joints=3"):
        AILConfig(agent_joints=4).validate()
    with pytest.raises(ValueError, match="steps must be a positive integer budget, got 0"):
        AILConfig(steps=0).validate()
    with pytest.raises(ValueError, match="attention needs a shared extractor"):
        AILConfig(method="airl+cca", attention=True).validate()
    with pytest.raises(ValueError, match="needs time-aligned SA/TA pairs"):
        AILConfig(method="airl+ae", ppo=dataclasses.replace(SMALL_PPO, num_envs=1, minibatch_size=50)).validate()
    with pytest.raises(ValueError, match="action_prior must be a finite number"):
        AILConfig(action_prior=-1.0).validate()
    AILConfig(expert_joints=3, agent_joints=3).validate()  # same-dimension imitation is allowed
    config = AILConfig(method="gail+shaping+mmd", insert_slot=(1,), insert_value="random")
    assert AILConfig.from_dict(config.to_dict()) == config


@pytest.fixture
def tiny_budget(monkeypatch, tmp_path):
    monkeypatch.setitem(experiments.BUDGETS, "tiny", Budget("tiny", {n: 6400 for n in range(2, 7)}, 800, 800, 1))
    monkeypatch.setattr(experiments, "CURVE_EPISODES", 4)
    return tmp_path / "results"


@pytest.mark.parametrize("method", TABLE1)
def test_every_method_runs_end_to_end(tiny_budget, method):
    config = AILConfig(method=method, steps=1600, ppo=SMALL_PPO, action_prior=1.0 if "gail" in method else 0.0)
    final = run_imitation(config, "tiny", tiny_budget, progress=False)
    directory = imitation_dir(config, "tiny", tiny_budget)
    saved = read_json(directory / "config.json")
    assert saved["ail"] == config.to_dict() and "xdimlib" in saved and saved["budget"] == "tiny"
    rows = read_metrics(directory / "metrics.csv")
    assert [r["step"] for r in rows] == [400, 800, 1200, 1600]
    assert {"sa_return", "ta_return", "disc_loss", "acc_expert", "acc_agent", "domain_loss", "steps_per_s"} <= set(rows[0])
    assert final["env_steps"] == 1600 and final["action_prior"] == config.action_prior
    for key in ("ta_ret", "ratio_random", "ratio_zero", "ta_final_distance", "ta_success_rate", "sa_ret"):
        assert np.isfinite(final[key])
    assert final["ratio_random"] == pytest.approx(
        (final["ta_ret"] - final["ref_random"]) / (final["ref_expert"] - final["ref_random"]))


def test_attention_is_logged_and_results_load(tiny_budget):
    configs = [AILConfig(method="airl+shaping", attention=True, steps=800, ppo=SMALL_PPO, seed=s) for s in (0, 1)]
    for c in configs:
        run_imitation(c, "tiny", tiny_budget, progress=False)
    rows = read_metrics(imitation_dir(configs[0], "tiny", tiny_budget) / "metrics.csv")
    att = [k for k in rows[0] if k.startswith("att[")]
    assert att[0] == "att[cos θ1]" and att[-1] == "att[z_t]" and len(att) == 15
    assert sum(rows[-1][k] for k in att) == pytest.approx(1.0, abs=1e-5)
    df = load_results(configs, "tiny", tiny_budget)
    assert list(df["seed"]) == [0, 1] and {"method", "ta_ret", "ratio_zero", "wall_time_s"} <= set(df.columns)
    curves = load_curves(configs, "tiny", tiny_budget)
    assert len(curves) == 4 and "ref_expert" in curves


def test_interrupted_imitation_resumes_to_the_same_end(tiny_budget, monkeypatch):
    config = AILConfig(method="gail+shaping", steps=2000, ppo=SMALL_PPO)
    calls = {"n": 0}
    real = AILTrainer.iterate

    def dying(self):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt
        return real(self)

    monkeypatch.setattr(AILTrainer, "iterate", dying)
    with pytest.raises(KeyboardInterrupt):
        run_imitation(config, "tiny", tiny_budget, progress=False)
    monkeypatch.setattr(AILTrainer, "iterate", real)
    directory = imitation_dir(config, "tiny", tiny_budget)
    assert (directory / "checkpoint.pt").exists() and not (directory / "final.json").exists()
    final = run_imitation(config, "tiny", tiny_budget, progress=False)
    assert final["env_steps"] == 2000
    assert [r["step"] for r in read_metrics(directory / "metrics.csv")] == [400, 800, 1200, 1600, 2000]
    # a finished run is reused, not retrained
    monkeypatch.setattr(AILTrainer, "iterate", lambda self: pytest.fail("retrained a finished run"))
    assert run_imitation(config, "tiny", tiny_budget, progress=False) == final


def test_sweep_runs_on_any_executor_and_skips_finished_runs(tiny_budget, monkeypatch):
    from concurrent.futures import ThreadPoolExecutor

    configs = [AILConfig(method=m, steps=800, ppo=SMALL_PPO) for m in ("gail+shaping", "airl+cca")]
    with ThreadPoolExecutor(2) as pool:
        out = experiments.run_sweep(configs, "tiny", tiny_budget, executor=pool)
    assert [o["method"] for o in out] == ["gail+shaping", "airl+cca"]
    monkeypatch.setattr(experiments, "_execute", lambda phases, *a: pytest.fail("started work")
                        if any(phases) else None)
    assert experiments.run_sweep(configs, "tiny", tiny_budget) == out
    with pytest.raises(ValueError, match="unknown method"):
        experiments.run_sweep([AILConfig(method="nope")], "tiny", tiny_budget)
