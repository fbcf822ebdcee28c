import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from xdimlib import methods
from xdimlib.ail import AILConfig, AILTrainer, Discriminator
from xdimlib.envs import MAX_JOINTS, StateLayout
from xdimlib.methods import airl_logit, cca, grad_reverse, mmd2, parse_method
from xdimlib.ppo import PPOConfig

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
    disc = Discriminator(config, expert)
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
    disc = Discriminator(config, rng.normal(size=(50, 15)).astype(np.float32))
    w = disc.extractor.attention_weights()
    assert w.shape == (15,) and w.sum() == pytest.approx(1.0) and np.allclose(w, 1 / 15)
    disc.logits(torch.randn(4, 15), torch.randn(4, 15), torch.zeros(4), "sa").sum().backward()
    assert disc.extractor.attention.grad is not None and disc.extractor.attention.grad.abs().sum() > 0
    assert any(p is disc.extractor.attention for p in disc.optimizer.param_groups[0]["params"])


def _demos(rng, joints=3, episodes=4):
    d = StateLayout(joints).dim
    obs = rng.normal(size=(episodes, 50, d)).astype(np.float32)
    return obs, obs.copy(), rng.uniform(-1, 1, size=(episodes, 50, joints)).astype(np.float32)


def test_shaping_is_applied_to_target_states_only(rng):
    config = AILConfig(method="gail+shaping", insert_slot=3, insert_value=0.25, steps=800, ppo=SMALL_PPO)
    trainer = AILTrainer(config, *_demos(rng))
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
    disc = Discriminator(config, rng.normal(size=(100, 15)).astype(np.float32))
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
    disc = Discriminator(config, rng.normal(size=(100, 15)).astype(np.float32))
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
    assert parse_method("gail+common").label == "GAIL+common dims (beyond paper)"
    assert parse_method("airl+ae").label == "AE [Gupta+] (AIRL)"
    with pytest.raises(ValueError, match="known methods: gail\\+shaping, gail\\+cca"):
        parse_method("gail+magic")
    with pytest.raises(ValueError, match="unknown method 'gail\\+cca\\+mmd'"):
        parse_method("gail+cca+mmd")  # aligners need a shared extractor


@pytest.mark.parametrize("method, negatives, trains_sa", [
    ("gail+common", "ta", False), ("airl+shaping", "ta", False), ("gail+shaping", "sa+ta", True),
    ("gail+shaping+dann", "ta", True), ("airl+cca", "ta", True), ("airl+shaping", "sa", True)])
def test_the_discriminators_negatives_and_who_is_trained(rng, monkeypatch, method, negatives, trains_sa):
    config = AILConfig(method=method, negatives=negatives, insert_value="on-manifold", steps=800, ppo=SMALL_PPO)
    trainer = AILTrainer(config, *_demos(rng))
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
    np.testing.assert_allclose(methods.procrustes(a, a @ q), q, atol=1e-10)


def test_fair_cca_variants_keep_the_feature_space(rng):
    demos, turns = _demos(rng), {}
    for method in ("gail+cca", "gail+cca-aligned", "gail+cca-once"):
        trainer = AILTrainer(AILConfig(method=method, steps=2000, ppo=SMALL_PPO), *demos)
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
            np.testing.assert_allclose(new, raw @ methods.procrustes(xs @ raw, xs @ old), rtol=1e-4, atol=1e-5)
            assert drift(new) < 0.5 * drift(raw)  # the refit would have turned the features; aligned it barely does
        else:
            np.testing.assert_array_equal(new, old)
    assert turns["gail+cca-aligned"] > turns["gail+cca"]
    assert turns["gail+cca-once"] == pytest.approx(1.0)


def test_gwil_rewards_are_isometry_invariant_and_rank_distortions(rng):
    from xdimlib.gwil import gw_rewards
    expert = rng.normal(size=(50, 15))
    rotation, _ = np.linalg.qr(rng.normal(size=(15, 15)))
    same = gw_rewards(expert @ rotation + 3.0, expert)  # an isometric copy
    np.testing.assert_allclose(same, 0.0, atol=1e-8)
    distorted = expert.copy()
    distorted[:, :3] *= 3.0
    assert gw_rewards(distorted[:, :12], expert).mean() < -1.0  # another body, another shape: a cost


def test_gwil_trains_ta_alone_on_episode_rewards(rng, monkeypatch):
    config = AILConfig(method="gwil+raw", steps=800, ppo=SMALL_PPO, action_prior=1.0)
    trainer = AILTrainer(config, *_demos(rng))
    monkeypatch.setattr(AILTrainer, "_update_discriminator", lambda *a: pytest.fail("GWIL has no discriminator"))
    row = trainer.iterate()
    assert trainer.sa is None and trainer.env_steps == 400 and np.isfinite(row["ta_learned_reward"])
    assert trainer.progress(row)["acc"] == "nan/nan"  # no discriminator, no accuracies
    assert row["ta_learned_reward"] < 0  # GW costs and the action prior
    with pytest.raises(ValueError, match="gwil rewards whole episodes: ppo.num_steps must be 50"):
        AILConfig(method="gwil+raw", ppo=dataclasses.replace(SMALL_PPO, num_steps=25, minibatch_size=200)).validate()
    with pytest.raises(ValueError, match="unknown method 'gwil\\+shaping'"):
        AILConfig(method="gwil+shaping").validate()


def test_first_joints_reads_joints_1_to_m_and_the_target_of_each_body(rng):
    config = AILConfig(method="gail+first-joints", negatives="ta")
    ex = Discriminator(config, rng.normal(size=(50, 15)).astype(np.float32)).extractor
    assert ex.input_names() == ["cos θ1", "sin θ1", "θ̇1", "cos θ2", "sin θ2", "θ̇2", "x_t", "y_t", "z_t"]
    se, ta = torch.randn(4, 15), torch.randn(4, 12)
    torch.testing.assert_close(ex.select(se, "se"), se[:, [0, 3, 6, 1, 4, 7, 12, 13, 14]])
    torch.testing.assert_close(ex.select(ta, "ta"), ta[:, [0, 2, 4, 1, 3, 5, 9, 10, 11]])
    assert ex.features(ta, "ta").shape == (4, config.disc.hidden)


def _fit_on_two_bodies(ex: methods.Gate, rng: np.random.Generator,
                       tie: tuple[str, str] | None = None) -> dict[str, float]:
    """100 fits of a gate on SA and TA states alike on the common dims and apart on the joints; the last row.
    ``tie``: two common dims that are one value in TA's states and independent in SA's (alike one at a time)."""
    common = rng.normal(size=(400, 6)).astype(np.float32)
    sa_obs = np.concatenate([rng.normal(size=(400, 9)).astype(np.float32), common], -1)
    ta_obs = np.concatenate([rng.normal(size=(400, 6)).astype(np.float32), common.copy()], -1)
    if tie:
        a, b = (StateLayout(2).names.index(n) for n in tie)
        ta_obs[:, b] = ta_obs[:, a]
    return _fit(ex, sa_obs, ta_obs)


def _fit(ex: methods.Gate, sa_obs: np.ndarray, ta_obs: np.ndarray) -> dict[str, float]:
    """100 fits of a gate on one batch each of SA's and TA's next states; the last row."""
    rollout = lambda obs: SimpleNamespace(next_obs=obs[:, None], episode=np.zeros((len(obs), 1), int))  # noqa: E731
    generator = torch.Generator().manual_seed(0)
    for _ in range(100):
        row = ex.fit(rollout(sa_obs), rollout(ta_obs), generator)
    return row


def test_learned_gate_closes_the_dims_that_tell_the_bodies_apart(rng):
    """SA and TA alike on the common dims, apart on the joints: the gate closes the inserted joint and stays
    open on the fingertip and target; the discriminator's loss never moves the gate."""
    config = AILConfig(method="gail+gate", negatives="ta", insert_value="on-manifold")
    trainer_demos = rng.normal(size=(50, 15)).astype(np.float32)
    disc = Discriminator(config, trainer_demos)
    ex, L, M = disc.extractor, StateLayout(3), StateLayout(2)
    row = _fit_on_two_bodies(ex, rng)
    inserted = [f"gate[{n}]" for n in np.array(L.names)[L.joint(1)]]
    kept = [f"gate[{n}]" for n in StateLayout.COMMON]
    assert max(row[k] for k in inserted) < 0.5 < min(row[k] for k in kept)
    gate = ex.gate.detach().clone()
    disc.logits(torch.randn(8, 15), torch.randn(8, 15), torch.zeros(8), "ta").sum().backward()
    disc.optimizer.step()
    torch.testing.assert_close(ex.gate.detach(), gate)
    assert not {id(p) for p in disc.optimizer.param_groups[0]["params"]} & {id(ex.gate)}


def test_lean_gate_keeps_what_tells_the_expert_apart_and_shuts_the_rest(rng, monkeypatch):
    """SE apart from SA on the fingertip x only; SA and TA alike but for the inserted joint: the lean gate keeps
    x_f open, shuts the inserted joint and the dims that tell SE from SA nothing; the discriminator's loss
    moves neither the gate nor the probe. (A dearer open dim than the method's, so that 100 iterations do it.)"""
    monkeypatch.setattr(methods.LeanGate, "OPEN_PRICE", 0.3)
    config = AILConfig(method="gail+lean-gate", negatives="sa+ta", insert_value="on-manifold")
    L = StateLayout(3)
    x_f = L.names.index("x_f")
    demos = rng.normal(size=(400, 15)).astype(np.float32)
    demos[:, x_f] += 3.0
    disc = Discriminator(config, demos)
    ex = disc.extractor
    row = _fit_on_two_bodies(ex, rng)
    inserted = [f"gate[{n}]" for n in np.array(L.names)[L.joint(1)]]
    idle = [f"gate[{n}]" for n in ("y_f", "x_t", "y_t", "cos θ2", "θ̇3")]
    assert max(row[k] for k in inserted + idle) < 0.5 < row["gate[x_f]"]
    assert row["gate_probe_loss"] < 1.0  # it tells SE from SA (2 ln 2 ≈ 1.39 at chance)
    before = [p.detach().clone() for p in (ex.gate, *ex.probe.parameters())]
    disc.logits(torch.randn(8, 15), torch.randn(8, 15), torch.zeros(8), "ta").sum().backward()
    disc.optimizer.step()
    for p, q in zip((ex.gate, *ex.probe.parameters()), before):
        torch.testing.assert_close(p.detach(), q)


@pytest.mark.parametrize("method", ["gail+lean-gate", "gail+set-gate"])
def test_set_gate_shuts_one_of_two_dims_the_bodies_share_only_one_at_a_time(rng, monkeypatch, method):
    """SE apart from SA on x_f and x_t; in TA's states x_t is x_f, in SA's they are independent (alike one at a
    time): the lean gate, testing dims one at a time, keeps both; the set gate, testing them together, shuts
    one and keeps the other (and shuts the inserted joint)."""
    monkeypatch.setattr(methods.LeanGate, "OPEN_PRICE", 0.3)
    config = AILConfig(method=method, negatives="sa+ta", insert_value="on-manifold")
    L = StateLayout(3)
    demos = rng.normal(size=(400, 15)).astype(np.float32)
    demos[:, [L.names.index("x_f"), L.names.index("x_t")]] += 3.0
    ex = Discriminator(config, demos).extractor
    row = _fit_on_two_bodies(ex, rng, tie=("x_f", "x_t"))
    open_ = [row[f"gate[{n}]"] > 0.5 for n in ("x_f", "x_t")]
    assert max(row[f"gate[{n}]"] for n in np.array(L.names)[L.joint(1)]) < 0.5
    assert sum(open_) == (2 if method == "gail+lean-gate" else 1)


@pytest.mark.parametrize("method, kept, shut", [("gail+set-gate", "y_f", "x_f"), ("gail+match-gate", "x_f", "y_f")])
def test_match_gate_keeps_what_ta_matches_of_the_expert_and_set_gate_what_ta_shares_with_sa(rng, monkeypatch,
                                                                                              method, kept, shut):
    """SE apart from SA on x_f and y_f; TA where SE is on x_f and where SA is on y_f. The set gate (SA against TA)
    shuts x_f, on which the learners differ, and keeps y_f; the match gate (SE against TA) keeps x_f, on which TA
    is the expert's, and shuts y_f."""
    monkeypatch.setattr(methods.LeanGate, "OPEN_PRICE", 0.3)
    L, M = StateLayout(3), StateLayout(2)
    demos = rng.normal(size=(400, 15)).astype(np.float32)
    demos[:, [L.names.index("x_f"), L.names.index("y_f")]] += 3.0
    ex = Discriminator(AILConfig(method=method, negatives="sa+ta", insert_value="on-manifold"), demos).extractor
    sa_obs = rng.normal(size=(400, 15)).astype(np.float32)
    ta_obs = rng.normal(size=(400, 12)).astype(np.float32)
    ta_obs[:, M.names.index("x_f")] += 3.0
    row = _fit(ex, sa_obs, ta_obs)
    assert row[f"gate[{shut}]"] < 0.5 < row[f"gate[{kept}]"]


@pytest.mark.parametrize("method, kept", [("gail+experts-gate", 1), ("gail+experts-lean-gate", 2)])
def test_two_expert_lean_gate_keeps_dims_each_expert_shares_alone_the_set_test_one_of_them(rng, monkeypatch,
                                                                                          method, kept):
    """SE apart from SA on x_f, x_t and cos θ2; a second expert, of 4 joints, is SE's on x_f and x_t one at a time
    (x_t is its x_f, in SE's states they are independent) and not on cos θ2. The two-expert gate, testing the
    experts on the gated dims together, keeps one of x_f and x_t; the lean one, testing each dim alone, keeps
    both. Both shut cos θ2, on which the experts differ alone."""
    monkeypatch.setattr(methods.LeanGate, "OPEN_PRICE", 0.3)
    L, N = StateLayout(3), StateLayout(4)
    demos = rng.normal(size=(400, 15)).astype(np.float32)
    demos[:, [L.names.index(n) for n in ("x_f", "x_t", "cos θ2")]] += 3.0
    second = rng.normal(size=(400, 18)).astype(np.float32)
    second[:, N.names.index("x_f")] += 3.0
    second[:, N.names.index("x_t")] = second[:, N.names.index("x_f")]
    second[:, N.joint(4)] += 50.0
    config = AILConfig(method=method, negatives="sa+ta", insert_value="on-manifold")
    ex = Discriminator(config, demos, second).extractor
    row = _fit(ex, rng.normal(size=(400, 15)).astype(np.float32), rng.normal(size=(400, 12)).astype(np.float32))
    assert sum(row[f"gate[{n}]"] > 0.5 for n in ("x_f", "x_t")) == kept
    assert row["gate[cos θ2]"] < 0.5


def test_two_expert_gate_keeps_what_two_experts_share_and_shuts_how_their_bodies_differ(rng, monkeypatch):
    """SE apart from SA on x_f and y_f; a second expert, of 4 joints, is SE's on x_f and elsewhere on y_f, and far
    off on its last joint, which an L-joint arm at its base does not read: the two-expert gate keeps x_f and shuts
    y_f, whatever TA does; without the second expert's demonstrations it cannot fit."""
    monkeypatch.setattr(methods.LeanGate, "OPEN_PRICE", 0.3)
    L, N = StateLayout(3), StateLayout(4)
    demos = rng.normal(size=(400, 15)).astype(np.float32)
    demos[:, [L.names.index("x_f"), L.names.index("y_f")]] += 3.0
    second = rng.normal(size=(400, 18)).astype(np.float32)
    second[:, N.names.index("x_f")] += 3.0
    second[:, N.joint(4)] += 50.0
    config = AILConfig(method="gail+experts-gate", negatives="sa+ta", insert_value="on-manifold")
    assert config.second_expert_joints == 4
    ex = Discriminator(config, demos, second).extractor
    row = _fit(ex, rng.normal(size=(400, 15)).astype(np.float32), rng.normal(size=(400, 12)).astype(np.float32))
    assert row["gate[y_f]"] < 0.5 < row["gate[x_f]"]
    blind = Discriminator(config, demos).extractor  # a finished run's D is loaded so
    with pytest.raises(ValueError, match="fits on a second expert's demonstrations: none were given"):
        _fit(blind, demos, demos[:, :12])
    with pytest.raises(ValueError, match="needs the demonstrations of a second expert \\(4 joints\\)"):
        AILTrainer(config, demos[None], demos[None], demos[None, :, :3])
    with pytest.raises(ValueError, match="the second expert's demos have width 15, expected 18 for 4 joints"):
        AILTrainer(config, demos[None], demos[None], demos[None, :, :3], demos[None])
    with pytest.raises(ValueError, match="gail\\+set-gate reads no second expert's demonstrations"):
        AILTrainer(AILConfig(method="gail+set-gate"), demos[None], demos[None], demos[None, :, :3], second[None])
    with pytest.raises(ValueError, match="expert of more joints than L: expert_joints=6 must be at most 5"):
        AILConfig(method="gail+experts-gate", expert_joints=6).validate()
    with pytest.raises(ValueError, match="experts-gate shuts the dims its shaping inserts: insert_slot must name"):
        AILConfig(method="gail+experts-gate", insert_slot="random").validate()
    assert [n for n, m in zip(ex.input_names(), ex.movable) if not m] == ["cos θ1", "sin θ1", "θ̇1"]
    with torch.no_grad():
        ex.gate[:] = 3.0  # every gate open: the inserted joint stays shut
    torch.testing.assert_close(ex.mask(), ex.movable.float())


def test_two_expert_union_gate_takes_both_experts_states_as_positives(rng):
    """SE's transitions and then the 4-joint expert's, seen as a 3-joint arm at its base, are D's positives; the
    second expert's next states must come with its states, and AIRL with SA's log π on the positives is refused."""
    config = AILConfig(method="gail+experts-union-gate", negatives="sa+ta", insert_value="on-manifold", steps=800,
                       ppo=SMALL_PPO)
    obs, nxt, actions = _demos(rng)
    second, second_next = (rng.normal(size=(4, 50, StateLayout(4).dim)).astype(np.float32) for _ in range(2))
    trainer = AILTrainer(config, obs, nxt, actions, second, second_next)
    base = StateLayout(4).base_joints(3)
    torch.testing.assert_close(trainer.se_obs, torch.as_tensor(np.concatenate([obs, second[..., base]]).reshape(-1, 15)))
    torch.testing.assert_close(trainer.se_next[200:], torch.as_tensor(second_next[..., base].reshape(-1, 15)))
    plain = AILTrainer(AILConfig(method="gail+experts-lean-gate", negatives="sa+ta", insert_value="on-manifold",
                                 steps=800, ppo=SMALL_PPO), obs, nxt, actions, second, second_next)
    assert plain.se_obs.shape == (200, 15)  # the lean gate reads the second expert in its gate only
    with pytest.raises(ValueError, match="give its next states as second_next"):
        AILTrainer(config, obs, nxt, actions, second)
    with pytest.raises(ValueError, match="with airl the negatives must include 'ta'"):
        AILConfig(method="airl+experts-union-gate", negatives="sa", insert_value="on-manifold").validate()
    AILConfig(method="airl+experts-union-gate", negatives="ta", insert_value="on-manifold").validate()
    trainer.iterate()  # one round runs on both experts' positives


def test_the_settled_gate_stops_sa_and_its_gates_half_way_and_learns_ta_alone_as_negatives(rng):
    """Before half the run D's negatives are SA's and TA's and the gates train; after it SA takes no env steps, the
    gates stay as they are (their losses NaN, their values still logged) and D's negatives are TA's alone. Other
    negatives, and an aligner, are refused."""
    config = AILConfig(method="gail+experts-settled-gate", negatives="sa+ta", insert_value="on-manifold", steps=1600,
                       ppo=SMALL_PPO)
    obs, nxt, actions = _demos(rng)
    second, second_next = (rng.normal(size=(4, 50, StateLayout(4).dim)).astype(np.float32) for _ in range(2))
    trainer = AILTrainer(config, obs, nxt, actions, second, second_next)
    logits, read = trainer.disc.logits, []
    trainer.disc.logits = lambda *args: read.append(args[-1]) or logits(*args)
    rounds = []
    for _ in range(4):
        gate, read[:] = trainer.disc.extractor.gate.detach().clone(), []
        row = trainer.iterate()
        rounds.append((trainer.sa.steps, set(read), bool((trainer.disc.extractor.gate != gate).any()),
                       np.isnan(row["gate_probe_loss"]), row["gate[x_f]"]))
    sa_steps, agents, moved, nan_loss, _ = zip(*rounds)
    assert sa_steps == (400, 800, 800, 800)  # 1600 steps, settled at 800
    assert agents == ({"se", "sa", "ta"},) * 2 + ({"se", "ta"},) * 2
    assert moved == (True, True, False, False) and nan_loss == (False, False, True, True)
    assert rounds[2][4] == rounds[3][4] == float(torch.sigmoid(trainer.disc.extractor.gate.detach()[
        trainer.disc.extractor.input_names().index("x_f")]))
    with pytest.raises(ValueError, match="negatives must be 'sa\\+ta', got 'ta'"):
        AILConfig(method="gail+experts-settled-gate", negatives="ta", insert_value="on-manifold").validate()
    with pytest.raises(ValueError, match="stops SA half-way, and dann reads SA's features"):
        AILConfig(method="gail+experts-settled-gate+dann", negatives="sa+ta", insert_value="on-manifold").validate()


def test_the_agreement_gate_reads_each_dim_as_sharply_as_the_two_experts_agree(rng):
    """r_d is the two experts' correlation in dim d at the same step (clipped to [0, 1], 1 for a constant dim); D
    and the gates' probe get a dim the experts agree on whole, one they do not agree on as noise, and one between as
    r_d·x_d + noise; a finished run's D, loaded without the second expert, reads its r from its state."""
    config = AILConfig(method="gail+experts-agreement-gate", negatives="sa+ta", insert_value="on-manifold")
    names, obs = StateLayout(3).names, rng.normal(size=(4, 50, 15)).astype(np.float32)
    seen = rng.normal(size=(4, 50, 15)).astype(np.float32)  # the second expert as the gates read it
    x_f, cos_2, vel_2, z_t = (names.index(n) for n in ("x_f", "cos θ2", "θ̇2", "z_t"))
    seen[..., x_f], seen[..., cos_2] = obs[..., x_f], -obs[..., cos_2]
    seen[..., vel_2] = 0.6 * obs[..., vel_2] + 0.8 * seen[..., vel_2]
    obs[..., z_t] = seen[..., z_t] = 0.01
    second = np.zeros((4, 50, StateLayout(4).dim), np.float32)
    second[..., StateLayout(4).base_joints(3)] = seen
    disc = Discriminator(config, obs, second)
    r = disc.extractor.agreement
    assert r[x_f] == pytest.approx(1, abs=1e-5) and r[cos_2] == 0 and r[z_t] == 1
    assert r[vel_2] == pytest.approx(np.corrcoef(obs[..., vel_2].ravel(), seen[..., vel_2].ravel())[0, 1], abs=1e-5)

    ex, x = disc.extractor, torch.as_tensor(rng.normal(size=(20_000, 15)).astype(np.float32))
    state = ex.noise.get_state()

    def through(x: torch.Tensor) -> torch.Tensor:
        ex.noise.set_state(state)
        return ex.seen(x)

    def probed(x: torch.Tensor) -> torch.Tensor:  # the gates' probe, every gate open
        ex.noise.set_state(state)
        return ex.probed(x, torch.ones(15))

    for read in (through, probed):
        torch.testing.assert_close(read(x)[:, x_f], x[:, x_f])
        torch.testing.assert_close(read(x)[:, cos_2], read(x + 100 * torch.eye(15)[cos_2])[:, cos_2])
        assert np.corrcoef(read(x)[:, vel_2], x[:, vel_2])[0, 1] == pytest.approx(float(r[vel_2]), abs=0.02)
    loaded = Discriminator(config, obs)
    loaded.load_state_dict(disc.state_dict())
    torch.testing.assert_close(loaded.extractor.agreement, r)
    with pytest.raises(ValueError, match="time-aligned demonstrations of the same episodes"):
        Discriminator(config, obs, second[:2])


def test_the_farthest_expert_gate_reads_the_expert_of_the_most_joints_as_its_second(rng):
    """The farthest-expert gate's second expert has ``MAX_JOINTS`` joints whatever SE's body (the agreement gate's,
    L + 1); it reads that expert's base joints for its agreement and positives, and refuses a nearer expert's."""
    for L in (3, 4, 5):
        near = AILConfig(method="gail+experts-agreement-gate", expert_joints=L, negatives="sa+ta",
                         insert_value="on-manifold")
        far = AILConfig(method="gail+experts-farthest-gate", expert_joints=L, negatives="sa+ta",
                        insert_value="on-manifold")
        assert (near.second_expert_joints, far.second_expert_joints) == (L + 1, MAX_JOINTS)
    config = AILConfig(method="gail+experts-farthest-gate", negatives="sa+ta", insert_value="on-manifold")
    names, obs = StateLayout(3).names, rng.normal(size=(4, 50, 15)).astype(np.float32)
    second = rng.normal(size=(4, 50, StateLayout(MAX_JOINTS).dim)).astype(np.float32)
    base = StateLayout(MAX_JOINTS).base_joints(3)
    x_f, cos_2 = names.index("x_f"), names.index("cos θ2")
    second[..., base[x_f]] = obs[..., x_f]  # the fingertip agrees, the rest is the far body's own
    r = Discriminator(config, obs, second).extractor.agreement
    assert r[x_f] == pytest.approx(1, abs=1e-5) and r[cos_2] < 0.1
    trainer_demos = rng.normal(size=(2, 10, 15)).astype(np.float32)
    with pytest.raises(ValueError, match=f"expected {StateLayout(MAX_JOINTS).dim} for {MAX_JOINTS} joints"):
        AILTrainer(config, trainer_demos, trainer_demos, rng.normal(size=(2, 10, 3)).astype(np.float32),
                   rng.normal(size=(2, 10, StateLayout(4).dim)).astype(np.float32))


def test_the_all_experts_gate_reads_each_dim_as_sharply_as_the_least_agreeing_other_body(rng):
    """The all-experts gate reads every body's expert but SE's and TA's: the farthest as its second, the others for
    its agreement only, which is the least of theirs; an expert of fewer joints is shaped as TA is (its missing joints
    agree at 0), one of more read at its base. A run given the wrong experts, or a slot that leaves a smaller expert
    no room, is refused before any training."""
    config = AILConfig(method="gail+experts-all-gate", expert_joints=4, agent_joints=3, negatives="sa+ta",
                       insert_value="on-manifold")
    assert (config.second_expert_joints, config.other_expert_joints) == (MAX_JOINTS, (2, 5))
    assert AILConfig(method="gail+experts-farthest-gate", expert_joints=4).other_expert_joints == ()
    names = StateLayout(4).names
    obs = rng.normal(size=(4, 50, StateLayout(4).dim)).astype(np.float32)
    six = rng.normal(size=(4, 50, StateLayout(MAX_JOINTS).dim)).astype(np.float32)
    five = rng.normal(size=(4, 50, StateLayout(5).dim)).astype(np.float32)
    two = rng.normal(size=(4, 50, StateLayout(2).dim)).astype(np.float32)
    dims = {n: names.index(n) for n in ("x_f", "θ̇2", "θ̇4")}
    for other, layout in ((six, StateLayout(MAX_JOINTS)), (five, StateLayout(5))):
        base = layout.base_joints(4)
        for d in dims.values():  # both bigger experts agree with SE on x_f, θ̇2 and θ̇4
            other[..., base[d]] = obs[..., d]
    two[..., StateLayout(2).names.index("x_f")] = obs[..., dims["x_f"]]
    two[..., StateLayout(2).names.index("θ̇2")] = obs[..., dims["θ̇4"]]  # slot 1 inserted: its joint 2 is SE's 4
    r = Discriminator(config, obs, six, {2: two, 5: five}).extractor.agreement
    assert r[dims["x_f"]] == pytest.approx(1, abs=1e-5) and r[dims["θ̇4"]] == pytest.approx(1, abs=1e-5)
    assert r[dims["θ̇2"]] == 0  # the 2-joint arm has no joint there: shaping holds it at θ = 0
    far = Discriminator(AILConfig(method="gail+experts-farthest-gate", expert_joints=4, agent_joints=3,
                                  negatives="sa+ta", insert_value="on-manifold"), obs, six).extractor.agreement
    assert bool((r <= far + 1e-6).all()) and far[dims["θ̇2"]] == pytest.approx(1, abs=1e-5)
    demos, actions = obs[:, :10], rng.normal(size=(4, 10, 4)).astype(np.float32)
    with pytest.raises(ValueError, match=r"experts of \[2, 5\] joints, given \[5\]"):
        AILTrainer(config, demos, demos, actions, six[:, :10], six[:, :10], {5: five[:, :10]})
    with pytest.raises(ValueError, match="the 2-joint expert's demos have width 15, expected 12"):
        AILTrainer(config, demos, demos, actions, six[:, :10], six[:, :10], {2: obs[:, :10, :15], 5: five[:, :10]})
    with pytest.raises(ValueError, match="insert_slot=4 leaves no room for its 2 missing joints"):
        dataclasses.replace(config, insert_slot=4).validate()
    with pytest.raises(ValueError, match="insert_slot must be one joint number, got \\(2,\\)"):
        dataclasses.replace(config, insert_slot=(2,)).validate()


def test_the_all_experts_union_gate_takes_every_other_bodys_expert_as_positives(rng):
    """SE's transitions, the 6-joint expert's at its base, then each other body's expert's in SE's layout (the 2-joint
    one shaped as TA is, the 5-joint one at its base) are D's positives; their next states must come with them. The
    all-experts gate reads the same experts for its agreement only."""
    config = AILConfig(method="gail+experts-all-union-gate", expert_joints=4, agent_joints=3, negatives="sa+ta",
                       insert_value="on-manifold", steps=800, ppo=SMALL_PPO)
    obs, nxt, actions = _demos(rng, joints=4)
    six, six_next = (rng.normal(size=(4, 50, StateLayout(MAX_JOINTS).dim)).astype(np.float32) for _ in range(2))
    others = {j: rng.normal(size=(4, 50, StateLayout(j).dim)).astype(np.float32) for j in (2, 5)}
    others_next = {j: rng.normal(size=x.shape).astype(np.float32) for j, x in others.items()}
    trainer = AILTrainer(config, obs, nxt, actions, six, six_next, others, others_next)
    width = StateLayout(4).dim
    assert trainer.se_obs.shape == (4 * 200, width)
    two = torch.as_tensor(config.in_expert_layout(others[2], 2)).reshape(-1, width)
    five_next = torch.as_tensor(others_next[5][..., StateLayout(5).base_joints(4)]).reshape(-1, width)
    torch.testing.assert_close(trainer.se_obs[400:600], two)
    torch.testing.assert_close(trainer.se_next[600:], five_next)
    assert bool((two[:, StateLayout(4).names.index("θ̇2")] == 0).all())  # a joint the 2-joint arm lacks: θ = 0
    alone = AILTrainer(dataclasses.replace(config, method="gail+experts-all-gate"), obs, nxt, actions, six, six_next,
                       others, others_next)
    assert alone.se_obs.shape == (2 * 200, width)  # SE and the 6-joint expert only
    with pytest.raises(ValueError, match="the 5-joint expert's transitions as positives: give its next states as others_next"):
        AILTrainer(config, obs, nxt, actions, six, six_next, others, {2: others_next[2]})
    trainer.iterate()  # one round runs on every expert's positives


def test_the_bounded_gate_reads_a_value_beyond_ses_range_as_ses_extreme(rng):
    """The bounded gate clamps each standardised dim to the range of SE's demonstrations before the blur, in what D
    and the gates' probe read: within it, it reads as the all-experts union gate does; any value beyond it, however far,
    as SE's extreme. A finished run's D keeps the range."""
    config = AILConfig(method="gail+experts-bounded-gate", expert_joints=4, agent_joints=3, negatives="sa+ta",
                       insert_value="on-manifold")
    obs = rng.normal(size=(4, 50, StateLayout(4).dim)).astype(np.float32)
    six = rng.normal(size=(4, 50, StateLayout(MAX_JOINTS).dim)).astype(np.float32)
    others = {j: rng.normal(size=(4, 50, StateLayout(j).dim)).astype(np.float32) for j in (2, 5)}
    d = StateLayout(4).names.index("θ̇4")
    for x, i in ((six, StateLayout(MAX_JOINTS).base_joints(4)[d]), (others[5], StateLayout(5).base_joints(4)[d]),
                 (others[2], StateLayout(2).names.index("θ̇2"))):  # every other expert half agrees with SE on θ̇4
        x[..., i] = 0.6 * obs[..., d] + 0.8 * x[..., i]
    bounded = Discriminator(config, obs, six, others).extractor
    union = Discriminator(dataclasses.replace(config, method="gail+experts-all-union-gate"), obs, six, others).extractor
    assert 0 < float(bounded.agreement[d]) < 1  # a dim read through the blur, neither whole nor noise
    se = bounded.demo_states
    torch.testing.assert_close(bounded.low, se.min(0).values)
    torch.testing.assert_close(bounded.high, se.max(0).values)
    state = bounded.noise.get_state()

    def read(ex: methods.ExpertsAllUnionGate, x: torch.Tensor, probe: bool = False) -> torch.Tensor:
        ex.noise.set_state(state)
        return ex.probed(x, torch.ones(x.shape[1])) if probe else ex.seen(x)

    x, far, edge = se[:200], se[:200].clone(), se[:200].clone()
    far[:, d], edge[:, d] = 1000.0, bounded.high[d]
    for probe in (False, True):
        torch.testing.assert_close(read(bounded, x, probe), read(union, x, probe))
        torch.testing.assert_close(read(bounded, far, probe), read(bounded, edge, probe))
        assert not torch.allclose(read(union, far, probe), read(union, edge, probe))
    loaded = Discriminator(config, rng.normal(size=obs.shape).astype(np.float32))  # its own range, until replaced
    assert not torch.allclose(loaded.extractor.high, bounded.high)
    loaded.load_state_dict(Discriminator(config, obs, six, others).state_dict())
    torch.testing.assert_close(loaded.extractor.high, bounded.high)


def test_the_stepwise_gate_keeps_a_dim_every_expert_follows_step_by_step_however_its_marginal_differs(rng,
                                                                                                     monkeypatch):
    """SE apart from SA on x_f and y_f. Every other body's expert differs from SE in both dims' marginals, but its
    y_f is SE's at the same step, shifted (r = 1), its x_f independent of SE's (r ≈ 0). The bounded gate, testing
    the experts by each dim's marginal alone, shuts both; the stepwise gate weighs each dim's test by 1 − r and keeps
    y_f, shutting x_f."""
    monkeypatch.setattr(methods.LeanGate, "OPEN_PRICE", 0.3)
    L = StateLayout(4)
    obs = rng.normal(size=(4, 100, L.dim)).astype(np.float32)
    x_f, y_f = (L.names.index(n) for n in ("x_f", "y_f"))
    obs[..., [x_f, y_f]] += 3.0
    experts = {j: rng.normal(size=(4, 100, StateLayout(j).dim)).astype(np.float32) for j in (2, 5, MAX_JOINTS)}
    for j, x in experts.items():
        x[..., StateLayout(j).names.index("y_f")] = obs[..., y_f] - 3.0
    config = AILConfig(method="gail+experts-stepwise-gate", expert_joints=4, agent_joints=3, negatives="sa+ta",
                       insert_value="on-manifold")
    others = {j: experts[j] for j in (2, 5)}
    sa, ta = (rng.normal(size=(400, StateLayout(j).dim)).astype(np.float32) for j in (4, 3))
    rows = {}
    for method in ("gail+experts-bounded-gate", "gail+experts-stepwise-gate"):
        ex = Discriminator(dataclasses.replace(config, method=method), obs, experts[MAX_JOINTS], others).extractor
        rows[method] = _fit(ex, sa, ta)
    r = ex.agreement
    assert r[y_f] == pytest.approx(1, abs=1e-5) and r[x_f] < 0.2
    torch.testing.assert_close(ex.test_weights(), 1 - r)
    assert max(rows["gail+experts-bounded-gate"][f"gate[{n}]"] for n in ("x_f", "y_f")) < 0.5
    assert rows["gail+experts-stepwise-gate"]["gate[x_f]"] < 0.5 < rows["gail+experts-stepwise-gate"]["gate[y_f]"]


def test_a_closed_gate_carries_no_information(rng):
    """With a dim's gate shut, the discriminator's features are the same whatever that dim holds; an open
    gate passes its dim whole."""
    disc = Discriminator(AILConfig(method="gail+gate"), rng.normal(size=(50, 15)).astype(np.float32))
    ex = disc.extractor
    with torch.no_grad():
        ex.gate[0] = -1.0  # shut (σ < 0.5); the others open
    x = torch.zeros(4, 15)

    def features(x: torch.Tensor, seed_state: torch.Tensor) -> torch.Tensor:
        ex.noise.set_state(seed_state)
        return ex.features(x, "ta")

    state = ex.noise.get_state()
    torch.testing.assert_close(features(x, state), features(x + torch.eye(15)[0] * 100, state))
    assert not torch.allclose(features(x, state), features(x + torch.eye(15)[1], state))
    torch.testing.assert_close(ex.mask(), torch.tensor([0.0] + [1.0] * 14))


def test_method_constants_are_part_of_the_run_identity(monkeypatch):
    from xdimlib.runs import imitation_spec
    gate, common = AILConfig(method="gail+gate"), AILConfig(method="gail+common")
    assert "method_settings" not in imitation_spec(common, "quick")
    before = imitation_spec(gate, "quick")
    assert before["method_settings"]["gate.KEEP_PRICE"] == methods.Gate.KEEP_PRICE
    monkeypatch.setattr(methods.Gate, "KEEP_PRICE", 0.5)
    assert imitation_spec(gate, "quick") != before
