"""The gate (``imitation.methods.gate``): its two presets and the spec's parts, each on states built so that one
outcome is right."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from xdimlib.imitation.ail import AILConfig, AILTrainer, Discriminator
from xdimlib.imitation.methods import Gate, GateSpec
from xdimlib.imitation.methods.gate import LearnedGate, StepwiseGate
from xdimlib.learn.ppo import PPOConfig
from xdimlib.pipeline.runs import imitation_spec
from xdimlib.sim.envs import MAX_JOINTS, StateLayout

SMALL_PPO = PPOConfig(num_envs=8, minibatch_size=400, update_epochs=1)
STEPWISE = dict(method="gail+experts-stepwise-gate", expert_joints=4, agent_joints=3, negatives="sa+ta",
                insert_value="on-manifold")


def variant(base: type[Gate], **changes) -> type[Gate]:
    """A preset's gate with some of its spec changed (not registered: built directly)."""
    return type(f"{base.__name__}Variant", (base,), {"spec": dataclasses.replace(base.spec, **changes)})


def _fit(ex: Gate, sa_obs: np.ndarray, ta_obs: np.ndarray) -> dict[str, float]:
    """100 fits of a gate on one batch each of SA's and TA's next states; the last row."""
    rollout = lambda obs: SimpleNamespace(next_obs=obs[:, None], episode=np.zeros((len(obs), 1), int))  # noqa: E731
    generator = torch.Generator().manual_seed(0)
    for _ in range(100):
        row = ex.fit(rollout(sa_obs), rollout(ta_obs), generator)
    return row


def _two_bodies(rng, tie: tuple[str, str] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """SA's and TA's states alike on the common dims and apart on the joints; ``tie``: two common dims that are one
    value in TA's states and independent in SA's (alike one at a time)."""
    common = rng.normal(size=(400, 6)).astype(np.float32)
    sa = np.concatenate([rng.normal(size=(400, 9)).astype(np.float32), common], -1)
    ta = np.concatenate([rng.normal(size=(400, 6)).astype(np.float32), common.copy()], -1)
    if tie:
        a, b = (StateLayout(2).names.index(n) for n in tie)
        ta[:, b] = ta[:, a]
    return sa, ta


def _experts(rng, steps: int = 50) -> tuple[np.ndarray, dict[int, np.ndarray]]:
    """A 4-joint SE's demonstration states and those of the 2-, 5- and 6-joint experts (the stepwise gate's others)."""
    return (rng.normal(size=(4, steps, StateLayout(4).dim)).astype(np.float32),
            {j: rng.normal(size=(4, steps, StateLayout(j).dim)).astype(np.float32) for j in (2, 5, MAX_JOINTS)})


def test_the_learned_gate_closes_the_dims_that_tell_the_bodies_apart(rng):
    """SA and TA alike on the common dims, apart on the joints: the gate closes the inserted joint and stays open on
    the fingertip and target; the discriminator's loss never moves the gate."""
    config = AILConfig(method="gail+gate", negatives="ta", insert_value="on-manifold")
    disc = Discriminator(config, {3: rng.normal(size=(50, 15)).astype(np.float32)})
    ex, L = disc.extractor, StateLayout(3)
    row = _fit(ex, *_two_bodies(rng))
    inserted = [f"gate[{n}]" for n in np.array(L.names)[L.joint(1)]]
    assert max(row[k] for k in inserted) < 0.5 < min(row[f"gate[{n}]"] for n in StateLayout.COMMON)
    gate = ex.gate.detach().clone()
    disc.logits(torch.randn(8, 15), torch.randn(8, 15), torch.zeros(8), "ta").sum().backward()
    disc.optimizer.step()
    torch.testing.assert_close(ex.gate.detach(), gate)
    assert not {id(p) for p in disc.optimizer.param_groups[0]["params"]} & {id(ex.gate)}


def test_a_closed_gate_carries_no_information(rng):
    """With a dim's gate shut, the discriminator's features are the same whatever that dim holds; an open gate passes
    its dim whole."""
    ex = Discriminator(AILConfig(method="gail+gate"), {3: rng.normal(size=(50, 15)).astype(np.float32)}).extractor
    with torch.no_grad():
        ex.gate[0] = -1.0  # shut (σ < 0.5); the others open
    state, x = ex.noise.get_state(), torch.zeros(4, 15)

    def features(x: torch.Tensor) -> torch.Tensor:
        ex.noise.set_state(state)
        return ex.features(x, "ta")

    torch.testing.assert_close(features(x), features(x + torch.eye(15)[0] * 100))
    assert not torch.allclose(features(x), features(x + torch.eye(15)[1]))
    torch.testing.assert_close(ex.mask(), torch.tensor([0.0] + [1.0] * 14))


@pytest.mark.parametrize("test, kept", [("per-dim", 2), ("joint", 1)])
def test_a_joint_test_shuts_one_of_two_dims_the_bodies_share_only_one_at_a_time(rng, test, kept):
    """SE apart from SA on x_f and x_t; in TA's states x_t is x_f, in SA's they are independent: the per-dim test
    keeps both, the joint test shuts one of them; both shut the inserted joint."""
    config = AILConfig(method="gail+gate", negatives="sa+ta", insert_value="on-manifold")
    L = StateLayout(3)
    demos = rng.normal(size=(400, 15)).astype(np.float32)
    demos[:, [L.names.index("x_f"), L.names.index("x_t")]] += 3.0
    ex = variant(LearnedGate, test=test, price="probe", open_price=0.3)(config.context, {3: demos})
    row = _fit(ex, *_two_bodies(rng, tie=("x_f", "x_t")))
    assert max(row[f"gate[{n}]"] for n in np.array(L.names)[L.joint(1)]) < 0.5
    assert sum(row[f"gate[{n}]"] > 0.5 for n in ("x_f", "x_t")) == kept
    assert row["gate_probe_loss"] < 1.0  # the probe tells SE from SA (2 ln 2 ≈ 1.39 at chance)


def test_the_stepwise_gate_keeps_a_dim_every_expert_follows_step_by_step_however_its_marginal_differs(rng):
    """SE apart from SA on x_f and y_f. Every other body's expert differs from SE in both dims' marginals, but its y_f
    is SE's at the same step, shifted (r = 1), its x_f independent of SE's (r ≈ 0). Testing the experts by each dim's
    marginal alike shuts both; weighing each dim's test by 1 − r keeps y_f and shuts x_f."""
    config = AILConfig(**STEPWISE)
    L = StateLayout(4)
    obs, experts = _experts(rng, steps=100)
    x_f, y_f = (L.names.index(n) for n in ("x_f", "y_f"))
    obs[..., [x_f, y_f]] += 3.0
    for j, x in experts.items():
        x[..., StateLayout(j).names.index("y_f")] = obs[..., y_f] - 3.0
    sa, ta = (rng.normal(size=(400, StateLayout(j).dim)).astype(np.float32) for j in (4, 3))
    rows = {}
    for weighting in ("equal", "disagreement"):
        ex = variant(StepwiseGate, weighting=weighting, open_price=0.3)(config.context, {4: obs, **experts})
        rows[weighting] = _fit(ex, sa, ta)
    r = ex.agreement
    assert r[y_f] == pytest.approx(1, abs=1e-5) and r[x_f] < 0.2
    torch.testing.assert_close(ex.test_weights(), 1 - r)
    assert max(rows["equal"][f"gate[{n}]"] for n in ("x_f", "y_f")) < 0.5
    assert rows["disagreement"]["gate[x_f]"] < 0.5 < rows["disagreement"]["gate[y_f]"]


def test_the_stepwise_gates_agreement_is_the_least_of_every_other_experts(rng):
    """r_d is the least correlation, at the same step, of SE's states with each other expert's in SE's layout (the
    6- and 5-joint at their base, the 2-joint shaped as TA is: its missing joint agrees at 0); a finished run's D,
    loaded with SE's demonstrations alone, reads r from its state."""
    config = AILConfig(**STEPWISE)
    names = StateLayout(4).names
    obs, experts = _experts(rng)
    dims = {n: names.index(n) for n in ("x_f", "θ̇2", "θ̇4")}
    for j in (5, MAX_JOINTS):
        base = StateLayout(j).base_joints(4)
        for d in dims.values():  # both bigger experts agree with SE on x_f, θ̇2 and θ̇4
            experts[j][..., base[d]] = obs[..., d]
    two = StateLayout(2).names
    experts[2][..., two.index("x_f")] = obs[..., dims["x_f"]]
    experts[2][..., two.index("θ̇2")] = obs[..., dims["θ̇4"]]  # slot 1 inserted: its joint 2 is SE's 4
    disc = Discriminator(config, {4: obs, **experts})
    r = disc.extractor.agreement
    assert r[dims["x_f"]] == pytest.approx(1, abs=1e-5) and r[dims["θ̇4"]] == pytest.approx(1, abs=1e-5)
    assert r[dims["θ̇2"]] == 0  # the 2-joint arm has no joint there: shaping holds it at θ = 0
    loaded = Discriminator(config, {4: rng.normal(size=obs.shape).astype(np.float32)})
    loaded.load_state_dict(disc.state_dict())
    torch.testing.assert_close(loaded.extractor.agreement, r)
    torch.testing.assert_close(loaded.extractor.high, disc.extractor.high)
    with pytest.raises(ValueError, match="time-aligned demonstrations of the same episodes"):
        Discriminator(config, {4: obs, **experts, 5: experts[5][:2]})


def test_the_stepwise_gate_reads_each_dim_within_ses_range_through_the_blur(rng):
    """D and the probe read each standardised dim clamped to the range of SE's demonstrations, then as r_d·x_d plus
    noise: within the range as an unbounded gate does, any value beyond it as SE's extreme."""
    config = AILConfig(**STEPWISE)
    obs, experts = _experts(rng)
    d = StateLayout(4).names.index("θ̇4")
    for j, x in experts.items():  # every other expert half agrees with SE on θ̇4
        i = StateLayout(j).base_joints(4)[d] if j > 4 else StateLayout(2).names.index("θ̇2")
        x[..., i] = 0.6 * obs[..., d] + 0.8 * x[..., i]
    bounded = StepwiseGate(config.context, {4: obs, **experts})
    unbounded = variant(StepwiseGate, bound=False)(config.context, {4: obs, **experts})
    assert 0 < float(bounded.agreement[d]) < 1  # read through the blur, neither whole nor noise
    se, state = bounded.demo_states, bounded.noise.get_state()
    torch.testing.assert_close(bounded.low, se.min(0).values)

    def read(ex: Gate, x: torch.Tensor) -> torch.Tensor:
        ex.noise.set_state(state)
        return ex.blurred(x)

    x, far, edge = se[:200], se[:200].clone(), se[:200].clone()
    far[:, d], edge[:, d] = 1000.0, bounded.high[d]
    torch.testing.assert_close(read(bounded, x), read(unbounded, x))
    torch.testing.assert_close(read(bounded, far), read(bounded, edge))
    assert not torch.allclose(read(unbounded, far), read(unbounded, edge))


def _sources(rng, joints: tuple[int, ...], episodes: int = 4, steps: int = 50) -> dict[int, SimpleNamespace]:
    out = {}
    for j in joints:
        obs = rng.normal(size=(episodes, steps, StateLayout(j).dim)).astype(np.float32)
        out[j] = SimpleNamespace(obs=obs, next_obs=rng.normal(size=obs.shape).astype(np.float32),
                                 actions=rng.uniform(-1, 1, size=(episodes, steps, j)).astype(np.float32))
    return out


def test_the_stepwise_gate_takes_every_experts_transitions_as_positives(rng):
    """SE's transitions, the 6-joint expert's at its base, then the 2-joint one's shaped as TA is and the 5-joint one's
    at its base are D's positives; the trainer is given exactly the experts the method reads."""
    config = AILConfig(**STEPWISE, steps=800, ppo=SMALL_PPO)
    assert config.source_joints == (4, MAX_JOINTS, 2, 5)
    sources = _sources(rng, config.source_joints)
    trainer = AILTrainer(config, sources)
    width = StateLayout(4).dim
    assert trainer.se_obs.shape == (4 * 200, width)
    two = torch.as_tensor(config.context.in_expert_layout(sources[2].obs, 2)).reshape(-1, width)
    five_next = torch.as_tensor(sources[5].next_obs[..., StateLayout(5).base_joints(4)]).reshape(-1, width)
    torch.testing.assert_close(trainer.se_obs[400:600], two)
    torch.testing.assert_close(trainer.se_next[600:], five_next)
    assert bool((two[:, StateLayout(4).names.index("θ̇2")] == 0).all())  # a joint the 2-joint arm lacks: θ̇ = 0
    with pytest.raises(ValueError, match="reads the demonstrations of the experts of 4, 6, 2, 5 joints, given those "
                                         "of 2, 4, 6"):
        AILTrainer(config, {j: sources[j] for j in (2, 4, 6)})
    with pytest.raises(ValueError, match="the 2-joint expert's demos have states of width 18, expected 12"):
        AILTrainer(config, {**sources, 2: sources[4]})
    with pytest.raises(ValueError, match="the 5-joint expert's demos have next states shaped \\(4, 10, 21\\), its "
                                         "states \\(4, 50, 21\\)"):
        AILTrainer(config, {**sources, 5: SimpleNamespace(obs=sources[5].obs, next_obs=sources[5].next_obs[:, :10],
                                                          actions=None)})
    trainer.iterate()  # one round runs on every expert's positives


def test_the_stepwise_gate_settles_half_way_then_learns_ta_alone_as_negatives(rng):
    """Before half the run D's negatives are SA's and TA's and the gates train; after it SA takes no env steps, the
    gates stay as they are (their losses NaN, their values still logged) and D's negatives are TA's alone."""
    config = AILConfig(**STEPWISE, steps=1600, ppo=SMALL_PPO)
    trainer = AILTrainer(config, _sources(rng, config.source_joints))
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
    x_f = trainer.disc.extractor.input_names().index("x_f")
    assert rounds[2][4] == rounds[3][4] == float(torch.sigmoid(trainer.disc.extractor.gate.detach()[x_f]))


def test_the_stepwise_gate_shuts_what_shaping_inserts_and_needs_its_experts_to_fit(rng):
    """Its adversary never sees TA, so the dims shaping fills stay shut however open their gates; a finished run's
    D, loaded without the other experts, cannot fit."""
    config = AILConfig(**STEPWISE)
    obs, _ = _experts(rng)
    ex = Discriminator(config, {4: obs}).extractor
    assert [n for n, m in zip(ex.input_names(), ex.movable) if not m] == ["cos θ1", "sin θ1", "θ̇1"]
    with torch.no_grad():
        ex.gate[:] = 3.0
    torch.testing.assert_close(ex.mask(), ex.movable.float())
    with pytest.raises(ValueError, match="fits on a second expert's demonstrations: none were given"):
        _fit(ex, obs[0], obs[0, :, :15])


@pytest.mark.parametrize("fields, message", [
    ({"expert_joints": 6, "agent_joints": 3}, "expert of more joints than L: expert_joints=6 must be at most 5"),
    ({"insert_slot": "random"}, "shuts the dims its shaping inserts: insert_slot must name fixed slots"),
    ({"method": "airl+experts-stepwise-gate", "negatives": "sa"}, "with airl the negatives must include 'ta'"),
    ({"negatives": "ta"}, "negatives must be 'sa\\+ta', got 'ta'"),
    ({"insert_slot": (2,)}, "insert_slot must be one joint number, got \\(2,\\)"),
    ({"insert_slot": 4}, "insert_slot=4 leaves no room for its 2 missing joints")])
def test_the_stepwise_gate_refuses_settings_it_cannot_honour_before_any_training(fields, message):
    with pytest.raises(ValueError, match=message):
        AILConfig(**{**STEPWISE, **fields}).validate()


def test_the_registry_lists_no_aligner_with_a_gate_that_stops_sa():
    from xdimlib.imitation.methods import method_names
    assert "gail+gate+dann" in method_names() and "gail+experts-stepwise-gate" in method_names()
    assert not [m for m in method_names() if m.startswith(("gail+experts-stepwise-gate+", "airl+experts-stepwise-gate+"))]


@pytest.mark.parametrize("changes, message", [
    ({"compared": "se-expert"}, "compared='se-expert' reads other experts: name a second_expert"),
    ({"bound": True}, "bound and weighting='disagreement' read the experts' agreement: set blur"),
    ({"settle_at": 1.5}, "settle_at must lie in \\(0, 1\\), got 1.5")])
def test_a_gate_spec_that_contradicts_itself_is_refused(changes, message):
    with pytest.raises(ValueError, match=message):
        GateSpec(**changes)


def test_a_gates_constants_are_part_of_the_run_identity(monkeypatch):
    gate, stepwise = AILConfig(method="gail+gate"), AILConfig(**STEPWISE)
    assert "method_settings" not in imitation_spec(AILConfig(method="gail+common"), "quick")
    assert imitation_spec(gate, "quick")["method_settings"] == {"gate.KEEP_PRICE": 0.05, "gate.GATE_INIT": 3.0,
                                                                "gate.GATE_LR": 0.01}
    assert set(imitation_spec(stepwise, "quick")["method_settings"]) == {
        f"experts-stepwise-gate.{k}" for k in ("OPEN_PRICE", "GATE_INIT", "GATE_LR", "SETTLE_AT")}
    before = imitation_spec(gate, "quick")
    monkeypatch.setattr(LearnedGate, "spec", dataclasses.replace(LearnedGate.spec, keep_price=0.5))
    assert imitation_spec(gate, "quick") != before
