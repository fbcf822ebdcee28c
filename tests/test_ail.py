import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from xdimlib.imitation.ail import AILConfig, AILTrainer, Discriminator
from xdimlib.imitation.methods import grad_reverse, parse_method
from xdimlib.imitation.methods.aligners import mmd2
from xdimlib.imitation.methods.extractors import cca, procrustes
from xdimlib.imitation.methods.heads import airl_logit
from xdimlib.learn.ppo import PPOConfig
from xdimlib.sim.envs import StateLayout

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
    disc = Discriminator(config, {3: demos})
    s, s2, lp = torch.randn(7, 15), torch.randn(7, 15), torch.randn(7)
    z, z2 = disc.extractor.features(s, "se"), disc.extractor.features(s2, "se")
    head = disc.head
    expected = head.r_phi(z).squeeze(-1) + config.ppo.gamma * head.v_psi(z2).squeeze(-1) - head.v_psi(z).squeeze(-1) - lp
    torch.testing.assert_close(disc.logits(s, s2, lp, "se"), expected)
    # AIRL rewards TA with r_φ of the state it reached, SA with −log(1 − D)
    torch.testing.assert_close(disc.reward(s, s2, lp, "ta"), head.r_phi(z2).squeeze(-1))
    torch.testing.assert_close(disc.reward(s, s2, lp, "sa"), F.softplus(expected))


@pytest.mark.parametrize("method", ["gail+shaping", "airl+shaping", "gail+common"])
def test_discriminator_loss_falls_on_separable_data(rng, method):
    config = AILConfig(method=method)
    expert = rng.normal(size=(512, 15)).astype(np.float32)
    expert[:, StateLayout(3).fingertip[0]] += 4.0  # experts sit further along x_f
    agent = rng.normal(size=(512, 15)).astype(np.float32)
    disc = Discriminator(config, {3: expert})
    xe, xa, zero = torch.as_tensor(expert), torch.as_tensor(agent), torch.zeros(512)

    def loss():
        return (F.binary_cross_entropy_with_logits(disc.logits(xe, xe, zero, "se"), torch.ones(512))
                + F.binary_cross_entropy_with_logits(disc.logits(xa, xa, zero, "sa"), torch.zeros(512)))

    first = loss().item()
    for _ in range(200):
        disc.optimizer.zero_grad()
        l = loss()
        l.backward()
        disc.optimizer.step()
    assert l.item() < 0.5 * first


def test_attention_vector_is_softmax_and_learnable(rng):
    config = AILConfig(method="gail+shaping", attention=True)
    disc = Discriminator(config, {3: rng.normal(size=(50, 15)).astype(np.float32)})
    w = disc.extractor.attention_weights()
    assert w.shape == (15,) and w.sum() == pytest.approx(1.0) and np.allclose(w, 1 / 15)
    disc.logits(torch.randn(4, 15), torch.randn(4, 15), torch.zeros(4), "sa").sum().backward()
    assert disc.extractor.attention.grad is not None and disc.extractor.attention.grad.abs().sum() > 0
    assert any(p is disc.extractor.attention for p in disc.optimizer.param_groups[0]["params"])


def _demos(rng, joints=3, episodes=4) -> dict[int, SimpleNamespace]:
    """SE's demonstrations as the trainer takes them (its sources, by joints)."""
    d = StateLayout(joints).dim
    obs = rng.normal(size=(episodes, 50, d)).astype(np.float32)
    actions = rng.uniform(-1, 1, size=(episodes, 50, joints)).astype(np.float32)
    return {joints: SimpleNamespace(obs=obs, next_obs=obs.copy(), actions=actions)}


def test_shaping_is_applied_to_target_states_only(rng):
    config = AILConfig(method="gail+shaping", insert_slot=3, insert_value=0.25, steps=800, ppo=SMALL_PPO)
    trainer = AILTrainer(config, _demos(rng))
    ta = trainer.ta.collect()
    s = trainer.disc.extractor.prepare(ta.obs, "ta", ta.episode)
    assert s.shape == (50, 8, 15)
    layout = StateLayout(3)
    np.testing.assert_array_equal(s[..., layout.joint(3)].numpy(), 0.25)
    np.testing.assert_array_equal(s[..., layout.common].numpy(), ta.obs[..., StateLayout(2).common])
    sa = trainer.sa.collect()
    np.testing.assert_array_equal(trainer.disc.extractor.prepare(sa.obs, "sa").numpy(), sa.obs)


def test_invalid_configs_fail_before_training():
    with pytest.raises(ValueError, match="unknown method 'gail\\+magic'"):
        AILConfig(method="gail+magic").validate()
    with pytest.raises(ValueError, match="unknown method 'airl\\+cca\\+dann'"):
        parse_method("airl+cca+dann")
    with pytest.raises(ValueError, match="agent_joints=4 must not exceed expert_joints=3"):
        AILConfig(agent_joints=4).validate()
    with pytest.raises(ValueError, match="steps must be a whole number of env steps from 1 to 10,000,000,000, got 0"):
        AILConfig(steps=0).validate()
    with pytest.raises(ValueError, match="curve_points must be a whole number from 1"):
        AILConfig(curve_points=0).validate()
    with pytest.raises(ValueError, match="negatives must be one of sa, ta, sa\\+ta, got 'se'"):
        AILConfig(negatives="se").validate()
    with pytest.raises(ValueError, match="negatives means nothing for gwil\\+raw"):
        AILConfig(method="gwil+raw", negatives="ta").validate()
    with pytest.raises(ValueError, match="attention needs a shared extractor"):
        AILConfig(method="airl+cca", attention=True).validate()
    with pytest.raises(ValueError, match="needs time-aligned SA/TA pairs"):
        AILConfig(method="airl+ae", ppo=dataclasses.replace(SMALL_PPO, num_envs=1, minibatch_size=50)).validate()
    with pytest.raises(ValueError, match="action_prior must be a finite number"):
        AILConfig(action_prior=-1.0).validate()
    AILConfig(expert_joints=3, agent_joints=3).validate()  # same-dimension imitation is allowed
    config = AILConfig(method="gail+shaping+mmd", insert_slot=(1,), insert_value="random")
    assert AILConfig.from_dict(config.to_dict()) == config



def test_dann_reverses_the_domain_gradient_into_f_eta(rng):
    config = AILConfig(method="gail+shaping+dann")
    disc = Discriminator(config, {3: rng.normal(size=(100, 15)).astype(np.float32)})
    x_sa, x_ta = torch.randn(64, 15), torch.randn(64, 15) + 1.0
    f_eta = list(disc.extractor.f_eta.parameters())[0]

    def grads(reverse: bool) -> tuple[torch.Tensor, torch.Tensor]:
        disc.zero_grad()
        z_sa, z_ta = disc.extractor.features(x_sa, "sa"), disc.extractor.features(x_ta, "ta")
        if reverse:
            loss, stats = disc.aligner.loss(z_sa, z_ta)
            assert np.isfinite(stats["domain_loss"])
        else:  # the same classifier loss without the reversal layer
            d_sa, d_ta = disc.aligner.domain(z_sa).squeeze(-1), disc.aligner.domain(z_ta).squeeze(-1)
            loss = (F.binary_cross_entropy_with_logits(d_sa, torch.zeros(64))
                    + F.binary_cross_entropy_with_logits(d_ta, torch.ones(64)))
        loss.backward()
        return f_eta.grad.clone(), list(disc.aligner.domain.parameters())[0].grad.clone()

    (g_rev, d_rev), (g_plain, d_plain) = grads(True), grads(False)
    assert g_plain.abs().sum() > 0
    torch.testing.assert_close(g_rev, -config.disc.dann_weight * g_plain)  # f_η ascends the domain loss
    torch.testing.assert_close(d_rev, d_plain)  # the classifier itself descends it


def test_autoencoder_features_are_detached_from_the_discriminator(rng):
    config = AILConfig(method="airl+ae")
    disc = Discriminator(config, {3: rng.normal(size=(100, 15)).astype(np.float32)})
    disc.extractor.norm_ta.fit(rng.normal(size=(100, 12)).astype(np.float32))
    assert not disc.extractor.features(torch.randn(8, 12), "ta").requires_grad
    disc.logits(torch.randn(8, 15), torch.randn(8, 15), torch.zeros(8), "sa").sum().backward()
    assert all(p.grad is None for p in disc.extractor.parameters())
    assert all(p.grad is not None for p in disc.head.parameters())
    optimised = {id(p) for p in disc.optimizer.param_groups[0]["params"]}
    assert not optimised & {id(p) for p in disc.extractor.parameters()}


def test_registry_lists_labels_and_names_bad_parts():
    names = parse_method("airl+shaping+dann")
    assert names.name == "airl+shaping+dann" and names.label == "AIRL+StateShaping+DANN" and names.paper
    assert parse_method("gail+common").label == "GAIL+common dims (beyond paper; told)"
    assert parse_method("airl+ae").label == "AE [Gupta+] (AIRL)"
    with pytest.raises(ValueError, match="unknown method 'gail\\+comon'; did you mean 'gail\\+common'"):
        parse_method("gail+comon")
    with pytest.raises(ValueError, match="heads gail, airl, gwil; extractors shaping, cca, ae, common, gate"):
        parse_method("gail+magic")
    with pytest.raises(ValueError, match="unknown method 'gail\\+cca\\+mmd'"):
        parse_method("gail+cca+mmd")  # aligners need a shared extractor


@pytest.mark.parametrize("method, negatives, trains_sa", [
    ("gail+common", "ta", False), ("airl+shaping", "ta", False), ("gail+shaping", "sa+ta", True),
    ("gail+shaping+dann", "ta", True), ("airl+cca", "ta", True), ("airl+shaping", "sa", True)])
def test_the_discriminators_negatives_and_who_is_trained(rng, monkeypatch, method, negatives, trains_sa):
    config = AILConfig(method=method, negatives=negatives, insert_value="on-manifold", steps=800, ppo=SMALL_PPO)
    trainer = AILTrainer(config, _demos(rng))
    seen = []
    real = Discriminator.logits

    def spy(self, x, x_next, log_pi, agent):
        seen.append((agent, bool(log_pi.abs().sum() > 0)))
        return real(self, x, x_next, log_pi, agent)

    monkeypatch.setattr(Discriminator, "logits", spy)
    row = trainer.iterate()
    assert (trainer.sa is not None) == trains_sa and trainer.env_steps == (800 if trains_sa else 400)
    assert np.isnan(row["sa_return"]) != trains_sa
    d_steps = config.disc.steps
    scored = {agent for agent, _ in seen[:d_steps * (1 + len(negatives.split("+")))]}
    assert scored == {"se", *negatives.split("+")}
    # AIRL's −log π term only where π_SA generates every negative (it cannot score SE's actions otherwise)
    uses_log_pi = method.startswith("airl") and negatives == "sa"
    assert {with_log_pi for agent, with_log_pi in seen if agent in ("se", "sa")} <= {uses_log_pi}


def test_procrustes_recovers_a_rotation(rng):
    a = rng.normal(size=(200, 4))
    q, _ = np.linalg.qr(rng.normal(size=(4, 4)))
    np.testing.assert_allclose(procrustes(a, a @ q), q, atol=1e-10)


def test_fair_cca_variants_keep_the_feature_space(rng):
    demos, turns = _demos(rng), {}
    for method in ("gail+cca", "gail+cca-aligned", "gail+cca-once"):
        trainer = AILTrainer(AILConfig(method=method, steps=2000, ppo=SMALL_PPO), demos)
        trainer.iterate()
        ex = trainer.disc.extractor
        old = ex.w_sa.numpy().astype(np.float64)
        sa, ta = trainer.sa.collect(), trainer.ta.collect()
        turns[method] = ex.fit(sa, ta, trainer.generator)["cca_turn"]
        xs = ex.norm_sa(torch.as_tensor(sa.next_obs.reshape(-1, 15))).numpy().astype(np.float64)
        xt = ex.norm_ta(torch.as_tensor(ta.next_obs.reshape(-1, 12))).numpy().astype(np.float64)
        raw, new = cca(xs, xt, 12, AILConfig().disc.cca_reg)[0], ex.w_sa.numpy().astype(np.float64)
        drift = lambda w: np.linalg.norm(xs @ w - xs @ old)  # noqa: E731
        if method == "gail+cca":  # the paper's: a fresh basis every iteration
            np.testing.assert_allclose(new, raw, rtol=1e-4, atol=1e-5)
        elif method == "gail+cca-aligned":  # the fresh basis, rotated as close to the old features as it gets
            np.testing.assert_allclose(new, raw @ procrustes(xs @ raw, xs @ old), rtol=1e-4, atol=1e-5)
            assert drift(new) < 0.5 * drift(raw)  # the refit would have turned the features; aligned it barely does
        else:
            np.testing.assert_array_equal(new, old)
    assert turns["gail+cca-aligned"] > turns["gail+cca"]
    assert turns["gail+cca-once"] == pytest.approx(1.0)


def test_gwil_rewards_are_isometry_invariant_and_rank_distortions(rng):
    from xdimlib.imitation.gwil import gw_rewards
    expert = rng.normal(size=(50, 15))
    rotation, _ = np.linalg.qr(rng.normal(size=(15, 15)))
    same = gw_rewards(expert @ rotation + 3.0, expert)  # an isometric copy
    np.testing.assert_allclose(same, 0.0, atol=1e-8)
    distorted = expert.copy()
    distorted[:, :3] *= 3.0
    assert gw_rewards(distorted[:, :12], expert).mean() < -1.0  # another body, another shape: a cost


def test_gwil_trains_ta_alone_on_episode_rewards(rng, monkeypatch):
    config = AILConfig(method="gwil+raw", steps=800, ppo=SMALL_PPO, action_prior=1.0)
    trainer = AILTrainer(config, _demos(rng))
    monkeypatch.setattr(AILTrainer, "_update_discriminator", lambda *a: pytest.fail("GWIL has no discriminator"))
    row = trainer.iterate()
    assert trainer.sa is None and trainer.env_steps == 400 and np.isfinite(row["ta_learned_reward"])
    assert trainer.progress(row)["acc"] == "nan/nan"  # no discriminator, no accuracies
    assert row["ta_learned_reward"] < 0  # GW costs and the action prior
    with pytest.raises(ValueError, match="gwil rewards whole episodes: ppo.num_steps must be 50"):
        AILConfig(method="gwil+raw", ppo=dataclasses.replace(SMALL_PPO, num_steps=25, minibatch_size=200)).validate()
    with pytest.raises(ValueError, match="unknown method 'gwil\\+shaping'"):
        AILConfig(method="gwil+shaping").validate()
