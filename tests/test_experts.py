import json
import pickle

import numpy as np
import pytest
import torch
from conftest import kill_at_call

from xdimlib.core.storage import CorruptFileError, load_checkpoint, load_npz, read_json, read_metrics, save_checkpoint
from xdimlib.learn.experts import ExpertConfig, load_demos, load_expert, make_demos, train_expert
from xdimlib.learn.ppo import PPO, PPOConfig

TINY = ExpertConfig(joints=2, seed=0, total_steps=4 * 400, select_every=800, select_episodes=4,
                    checkpoint_every=800, ppo=PPOConfig(num_envs=8, num_steps=50, minibatch_size=400, update_epochs=1))


def _params(agent):
    return torch.cat([p.detach().flatten() for p in agent.parameters()])


def test_train_expert_writes_a_complete_run(tmp_path):
    final = train_expert(TINY, tmp_path, progress=False)
    assert final["steps"] == TINY.total_steps == final["env_steps"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best.pt", "final.json", "metrics.csv"]
    assert read_json(tmp_path / "final.json") == final
    rows = read_metrics(tmp_path / "metrics.csv")
    assert [r["step"] for r in rows] == [400, 800, 1200, 1600]
    selected = [r["select_return"] for r in rows]
    assert np.isnan(selected[0]) and np.isnan(selected[2]) and np.isfinite(selected[1]) and np.isfinite(selected[3])
    assert final["select_return"] == max(selected[1], selected[3])
    assert final["best_step"] == (800 if selected[1] >= selected[3] else 1600)
    assert {"eval_ret", "eval_final_distance", "eval_success_rate"} <= set(final)
    assert set(final["artefacts"]) == {"best.pt", "metrics.csv"}


def test_killed_and_resumed_run_reaches_the_same_end(tmp_path, monkeypatch):
    straight = tmp_path / "straight"
    train_expert(TINY, straight, progress=False)

    killed = tmp_path / "killed"
    kill_at_call(monkeypatch, PPO, "update", 3)  # killed after the checkpoint at 800 steps
    with pytest.raises(KeyboardInterrupt):
        train_expert(TINY, killed, progress=False)
    monkeypatch.undo()
    assert load_checkpoint(killed / "checkpoint.pt")["trainer"]["ppo"]["steps"] == 800
    final = train_expert(TINY, killed, progress=False)
    assert final["steps"] == TINY.total_steps
    untimed = lambda d: [{k: v for k, v in r.items() if k != "steps_per_s"} for r in read_metrics(d / "metrics.csv")]  # noqa: E731
    assert [r["step"] for r in untimed(killed)] == [400, 800, 1200, 1600]
    np.testing.assert_equal(untimed(killed), untimed(straight))
    torch.testing.assert_close(_params(load_expert(killed)), _params(load_expert(straight)), rtol=0, atol=0)
    assert final["artefacts"]["best.pt"] == read_json(straight / "final.json")["artefacts"]["best.pt"]


def test_nan_loss_stops_with_the_step_and_keeps_the_last_checkpoint(tmp_path, monkeypatch):
    real = PPO.update
    calls = {"n": 0}

    def nan_rewards(self, rollout, rewards):
        calls["n"] += 1
        return real(self, rollout, rewards * np.nan if calls["n"] == 3 else rewards)

    monkeypatch.setattr(PPO, "update", nan_rewards)
    with pytest.raises(FloatingPointError, match="at step 1200"):
        train_expert(TINY, tmp_path, progress=False)
    assert load_checkpoint(tmp_path / "checkpoint.pt")["trainer"]["ppo"]["steps"] == 800


def test_demos_round_trip_and_validation(tmp_path):
    train_expert(TINY, tmp_path / "expert", progress=False)
    meta = make_demos(tmp_path / "expert", tmp_path / "demos", episodes=6)
    demos = load_demos(tmp_path / "demos")
    assert demos.obs.shape == (6, 50, 12) and demos.actions.shape == (6, 50, 2)
    assert demos.episode_end[:, -1].all() and not demos.episode_end[:, :-1].any()
    np.testing.assert_array_equal(demos.next_obs[:, :-1], demos.obs[:, 1:])
    assert meta["mean_return"] == pytest.approx(demos.rewards.sum(1).mean())
    assert meta["layout"]["dim"] == 12 and len(meta["expert_checkpoint_sha256"]) == 64
    # a shape that does not fit the layout is refused, naming the file
    arrays = load_npz(tmp_path / "demos" / "demos.npz")
    arrays["obs"] = arrays["obs"][..., :10]
    np.savez(tmp_path / "demos" / "demos.npz", **arrays)
    with pytest.raises(CorruptFileError, match=r"demos\.npz: obs has shape \(6, 50, 10\), expected \(6, 50, 12\)"):
        load_demos(tmp_path / "demos")
    with pytest.raises(FileNotFoundError, match="missing file: .*nowhere/demos.json"):
        load_demos(tmp_path / "nowhere")


class Evil:
    def __reduce__(self):
        return (print, ("this must never run",))


def test_loaders_never_execute_code(tmp_path):
    torch.save({"agent": Evil()}, tmp_path / "best.pt")
    with pytest.raises(CorruptFileError, match="best.pt"):
        load_expert(tmp_path)
    np.save(tmp_path / "x.npy", np.array([Evil()], dtype=object), allow_pickle=True)
    np.savez(tmp_path / "demos.npz", obs=np.array([Evil()], dtype=object))
    with pytest.raises(CorruptFileError, match="demos.npz"):
        load_npz(tmp_path / "demos.npz")
    (tmp_path / "meta.json").write_bytes(pickle.dumps({"a": 1}))
    with pytest.raises(CorruptFileError, match="meta.json"):
        read_json(tmp_path / "meta.json")


def test_corrupted_checkpoint_is_named(tmp_path):
    (tmp_path / "checkpoint.pt").write_bytes(b"\x00garbage")
    with pytest.raises(CorruptFileError, match="checkpoint.pt"):
        train_expert(TINY, tmp_path, progress=False)
    save_checkpoint(tmp_path / "checkpoint.pt", {"trainer": {"ppo": {}}, "elapsed": 0.0})
    with pytest.raises(CorruptFileError, match="checkpoint .*checkpoint.pt does not fit this run: KeyError"):
        train_expert(TINY, tmp_path, progress=False)
    with pytest.raises(FileNotFoundError, match="missing checkpoint: .*best.pt"):
        load_expert(tmp_path / "empty")


def test_config_validation():
    with pytest.raises(ValueError, match="joints must be an integer in 2..6"):
        ExpertConfig(joints=7).validate()
    with pytest.raises(ValueError, match="total_steps must be a whole number of env steps"):
        ExpertConfig(joints=2, total_steps=0).validate()
    assert ExpertConfig.from_dict(json.loads(json.dumps(TINY.to_dict()))) == TINY
