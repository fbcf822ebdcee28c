"""What TA imitates: held-out rollouts' states, the classifier that tells two sets of them apart, the views."""

import numpy as np
import pytest
import torch
from conftest import TINY_BUDGET

from xdimlib.core.storage import read_json
from xdimlib.imitation.ail import AILConfig, Discriminator
from xdimlib.imitation.methods.gate import PerDimClassifier
from xdimlib.learn.evaluate import evaluate, rollout, zero_policy
from xdimlib.learn.ppo import PPOConfig, policy_fn
from xdimlib.pipeline import runs
from xdimlib.reports import separability
from xdimlib.sim.envs import StateLayout
from xdimlib.sim.shaping import StateShaper


def test_rollout_states_end_at_the_scored_final_distance():
    score, states = rollout(lambda obs: np.full((obs.shape[0], 3), 0.3), 3, episodes=6)
    assert states.shape == (50, 6, StateLayout(3).dim)
    last = states[-1]
    layout = StateLayout(3)
    distance = np.linalg.norm(last[:, layout.fingertip[:2]] - last[:, layout.target[:2]], axis=1)
    assert distance.mean() == pytest.approx(score.final_distance, abs=1e-6)  # the last step's, not the next reset's
    assert score == evaluate(lambda obs: np.full((obs.shape[0], 3), 0.3), 3, episodes=6)


def test_separability_is_chance_for_one_distribution_and_one_for_two_apart(rng):
    a = rng.normal(size=(10, 40, 4))
    assert separability.separability(a, a.copy()) == 0.5  # the same states: no classifier can do better
    assert separability.separability(a, rng.normal(size=(10, 40, 4))) < 0.6  # fresh draws of the same law
    moved = separability.separability(a, rng.normal(size=(10, 40, 4)) + [0, 0, 0, 3])  # one dim moved by 3 sd
    assert moved == pytest.approx(0.933, abs=0.04)  # the best any classifier can do: Φ(1.5)
    with pytest.raises(ValueError, match="at least 2 episodes"):
        separability.separability(a[:, :1], a[:, :1])


def test_the_views_read_the_same_quantities_in_both_bodies():
    for L, M in ((3, 2), (5, 4), (4, 2)):
        for dims in separability.VIEWS.values():
            source, target = dims(StateLayout(L), M), dims(StateLayout(M), M)
            assert [StateLayout(L).names[i] for i in source] == [StateLayout(M).names[i] for i in target]


def test_a_policy_is_indistinguishable_from_itself_and_not_from_a_mover():
    still = separability.held_out_states(zero_policy(3), 3, episodes=20)
    assert still.shape == (50 // separability.EVERY, 20, StateLayout(3).dim)
    assert separability.views(still, 3, still.copy(), 3) == dict.fromkeys(separability.VIEWS, 0.5)
    mover = separability.held_out_states(lambda obs: np.ones((obs.shape[0], 2)), 2, episodes=20)
    assert min(separability.views(still, 3, mover, 2).values()) > 0.9


def test_finished_runs_are_scored_against_their_source_expert(tiny_copy):
    folders = []
    for seed in (0, 1):
        config = AILConfig(method="gail+common", negatives="ta", steps=1600, curve_episodes=4, seed=seed,
                           ppo=PPOConfig(num_envs=8, minibatch_size=400, update_epochs=1))
        runs.run_imitation(config, runs.imitation_inputs(config, TINY_BUDGET, tiny_copy, progress=False), tiny_copy,
                           progress=False)
        folders.append(runs.imitation_dir(config, TINY_BUDGET, tiny_copy))
    seen = separability.imitated_views(folders, episodes=8)
    assert len(seen) == 2 and all(set(s) == {*separability.VIEWS, separability.DISCRIMINATOR} for s in seen)
    # common's discriminator reads exactly the fingertip and target
    assert all(s[separability.DISCRIMINATOR] == s["fingertip and target"] for s in seen)
    assert all(0.0 <= v <= 1.0 for s in seen for v in s.values())
    assert read_json(folders[0] / "views-8.json")["settings"]["threads"] == separability.THREADS == 1
    for folder in folders:
        (folder / "views-8.json").unlink()
    threads = torch.get_num_threads()
    other = 2 if threads == 1 else 1
    torch.set_num_threads(other)  # a caller on another number of threads measures the same, and keeps its own
    try:
        assert seen == separability.imitated_views(folders, episodes=8)  # deterministic
        assert torch.get_num_threads() == other
    finally:
        torch.set_num_threads(threads)
    expert, _, _ = runs.imitation_policies(folders[0])
    source = separability.held_out_states(policy_fn(expert), 3, episodes=8)
    ta = separability.held_out_states(policy_fn(runs.imitation_policies(folders[1])[1]), 2, episodes=8)
    assert {k: seen[1][k] for k in separability.VIEWS} == separability.views(source, 3, ta, 2)  # its own expert's


def test_the_discriminators_view_is_what_its_gate_keeps_of_the_shaped_states(rng):
    demos = rng.normal(size=(50, 4, StateLayout(3).dim)).astype(np.float32)
    se = separability.held_out_states(lambda obs: np.full((obs.shape[0], 3), 0.2), 3, episodes=10)
    ta = separability.held_out_states(lambda obs: np.full((obs.shape[0], 2), -0.2), 2, episodes=10)
    disc = Discriminator(AILConfig(method="gail+gate", insert_value="on-manifold"), demos)
    with torch.no_grad():  # open the fingertip and target only
        disc.extractor.gate.copy_(torch.tensor([-3.0] * 9 + [3.0] * 6))
    assert separability.discriminator_view(disc, se, ta) == separability.views(se, 3, ta, 2)["fingertip and target"]
    disc = Discriminator(AILConfig(method="gail+shaping", insert_value="on-manifold"), demos)
    shaped = StateShaper(3, 2, 1, "on-manifold")(ta)
    assert separability.discriminator_view(disc, se, ta) == separability.separability(se, shaped)  # every dim, shaped
    assert np.isnan(separability.discriminator_view(Discriminator(AILConfig(method="gail+cca"), demos), se, ta))


def test_a_runs_views_are_kept_reused_and_measured_again_when_damaged_or_stale(tiny_copy, monkeypatch, capsys):
    config = AILConfig(method="gail+common", negatives="ta", steps=800, curve_episodes=4,
                       ppo=PPOConfig(num_envs=8, minibatch_size=400, update_epochs=1))
    runs.run_imitation(config, runs.imitation_inputs(config, TINY_BUDGET, tiny_copy, progress=False), tiny_copy,
                       progress=False)
    folder = runs.imitation_dir(config, TINY_BUDGET, tiny_copy)
    first = separability.imitated_views([folder], episodes=8)
    kept = folder / "views-8.json"
    assert kept.exists()
    measure = separability.held_out_states
    calls = []
    monkeypatch.setattr(separability, "held_out_states", lambda *a, **k: calls.append(a) or measure(*a, **k))
    assert separability.imitated_views([folder], episodes=8) == first and calls == []  # reused: nothing rolled out
    kept.write_text('{"views": ')  # damaged: named, moved aside, measured again
    assert separability.imitated_views([folder], episodes=8) == first and len(calls) == 2
    assert f"{kept}" in capsys.readouterr().err and (folder / "views-8.json.corrupt-1").exists()
    monkeypatch.setattr(separability, "STEPS", separability.STEPS // 2)  # measured with other settings: again
    again = separability.imitated_views([folder], episodes=8)
    assert len(calls) == 4 and set(again[0]) == set(first[0])


def test_the_per_dim_test_finds_the_one_dim_moved_and_no_other(rng):
    a, b = rng.normal(size=(10, 40, 4)), rng.normal(size=(10, 40, 4)) + [0, 0, 3, 0]  # dim 2 moved by 3 sd
    alone = separability.held_out_accuracy(a, b, lambda dim: PerDimClassifier(dim, 64))
    assert alone.shape == (4,)
    assert alone[2] == pytest.approx(0.933, abs=0.04)  # Φ(1.5), as a classifier on every dim finds
    assert max(np.delete(alone, 2)) < 0.6
