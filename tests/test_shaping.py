import numpy as np
import pytest
import torch

from xdimlib.sim.envs import ReacherEnv, StateLayout
from xdimlib.sim.shaping import StateShaper, resolve_slots, shape_state


def _two_joint_state():
    c1, c2, s1, s2, w1, w2 = 0.1, 0.2, 0.3, 0.4, 0.5, 0.6
    common = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    return np.array([c1, c2, s1, s2, w1, w2, *common]), common


def test_eq14_value_at_joint3():
    s, common = _two_joint_state()
    v = 9.0
    out = shape_state(s, 3, 2, slots=(3,), value=v)
    np.testing.assert_array_equal(out, [0.1, 0.2, v, 0.3, 0.4, v, 0.5, 0.6, v, *common])


def test_joint1_slot():
    s, common = _two_joint_state()
    out = shape_state(s, 3, 2, slots=(1,), value=0.0)
    np.testing.assert_array_equal(out, [0.0, 0.1, 0.2, 0.0, 0.3, 0.4, 0.0, 0.5, 0.6, *common])


def test_five_from_two_three_slots():
    s, common = _two_joint_state()
    out = shape_state(s, 5, 2, slots=(2, 3, 5), value=-1.0)
    v = -1.0
    np.testing.assert_array_equal(out, [0.1, v, v, 0.2, v, 0.3, v, v, 0.4, v, 0.5, v, v, 0.6, v, *common])
    assert out.shape == (StateLayout(5).dim,)


def test_identity_when_equal_joints():
    s, _ = _two_joint_state()
    assert shape_state(s, 2, 2, slots=()) is s
    shaper = StateShaper(2, 2)
    assert shaper(s) is s


def test_batched_numpy_and_torch_agree(rng):
    obs = rng.normal(size=(4, 7, 12)).astype(np.float32)
    a = shape_state(obs, 4, 2, slots=(1, 4), value=0.5)
    b = shape_state(torch.from_numpy(obs), 4, 2, slots=(1, 4), value=0.5)
    assert isinstance(b, torch.Tensor) and b.shape == (4, 7, 18)
    np.testing.assert_array_equal(a, b.numpy())
    layout = StateLayout(4)
    np.testing.assert_array_equal(a[..., layout.common], obs[..., 6:])  # common dims untouched
    np.testing.assert_array_equal(a[..., layout.joint(1)], 0.5)


def test_per_row_slots_and_values(rng):
    obs = rng.normal(size=(3, 12)).astype(np.float32)
    slots = np.array([[1], [2], [3]])
    values = np.array([7.0, 8.0, 9.0])
    out = shape_state(obs, 3, 2, slots, values)
    for i in range(3):
        np.testing.assert_array_equal(out[i], shape_state(obs[i], 3, 2, slots[i], values[i]))


def test_random_slot_fixed_within_episode():
    shaper = StateShaper(3, 2, insert_slot="random", seed=1)
    obs, _ = ReacherEnv(2).reset(seed=0)
    batch = np.tile(obs, (200, 1))
    episodes = np.repeat(np.arange(4), 50)
    out = shaper(batch, episodes)
    zero_slot = [tuple(np.flatnonzero(row[StateLayout(3).group("vel")] == 0.0) + 1) for row in out]
    for e in range(4):
        assert len(set(zero_slot[50 * e:50 * (e + 1)])) == 1
    many = shaper(np.tile(obs, (300, 1)), np.arange(300))
    chosen = {int(np.flatnonzero(row[StateLayout(3).group("sin")] == 0.0)[0]) for row in many}
    assert chosen == {0, 1, 2}  # every slot is drawn
    with pytest.raises(ValueError, match="episode id"):
        shaper(batch)


def test_fixed_random_and_random_values():
    obs = np.zeros((100, 12), dtype=np.float32)
    fixed = StateShaper(3, 2, insert_slot=3, insert_value="fixed-random", seed=4)
    a = fixed(obs)[:, 2]
    assert np.all(a == a[0]) and 0.0 <= a[0] <= 1.0 and a[0] != 0.0
    assert StateShaper(3, 2, insert_slot=3, insert_value="fixed-random", seed=4)(obs)[0, 2] == a[0]
    rand = StateShaper(3, 2, insert_slot=3, insert_value="random", seed=4)(obs)[:, 2]
    assert len(np.unique(rand)) == 100 and rand.min() >= 0 and rand.max() <= 1


def test_errors_name_the_parameter():
    s, _ = _two_joint_state()
    with pytest.raises(ValueError, match="agent_joints=3 must not exceed expert_joints=2"):
        resolve_slots(1, 2, 3)
    with pytest.raises(ValueError, match="insert_slot must be distinct joints in 1..3"):
        resolve_slots((4,), 3, 2)
    with pytest.raises(ValueError, match="insert_slot must name 2 slots"):
        resolve_slots((1,), 4, 2)
    with pytest.raises(ValueError, match="insert_slot must be distinct"):
        resolve_slots(4, 4, 2)  # slots 4 and 5, but a 4-joint layout ends at 4
    with pytest.raises(ValueError, match="insert_value must be finite"):
        StateShaper(3, 2, insert_value=float("nan"))
    with pytest.raises(ValueError, match="insert_value must be a number"):
        StateShaper(3, 2, insert_value="zero")
    with pytest.raises(ValueError, match="obs has width 15, expected 12 for agent_joints=2"):
        shape_state(np.zeros(15), 3, 2, slots=(1,))
    with pytest.raises(ValueError, match="slots must have L − M = 1 entries"):
        shape_state(s, 3, 2, slots=(1, 2))
    with pytest.raises(ValueError, match="slots must lie in 1..3"):
        shape_state(s, 3, 2, slots=(0,))


def test_on_manifold_shaping_inserts_a_joint_at_rest():
    obs, _ = ReacherEnv(2).reset(seed=3)
    layout = StateLayout(3)
    for shaped in (StateShaper(3, 2, insert_slot=2, insert_value="on-manifold")(obs),
                   StateShaper(3, 2, insert_slot=2, insert_value="on-manifold")(torch.as_tensor(obs)).numpy()):
        np.testing.assert_array_equal(shaped[layout.joint(2)], [1.0, 0.0, 0.0])  # cos θ2, sin θ2, θ̇2
        np.testing.assert_array_equal(shaped[layout.joint(1)], obs[StateLayout(2).joint(1)])
        np.testing.assert_array_equal(shaped[layout.joint(3)], obs[StateLayout(2).joint(2)])
        np.testing.assert_array_equal(shaped[layout.common], obs[StateLayout(2).common])


def test_a_shaper_names_the_dims_it_fills(rng):
    """``inserted`` is where the shaped state holds the inserted value (every group of each inserted joint)."""
    shaper = StateShaper(4, 2, (1, 3), "on-manifold")
    shaped = shaper(rng.normal(size=(5, StateLayout(2).dim)).astype(np.float32))
    L = StateLayout(4)
    np.testing.assert_array_equal(shaper.inserted(), np.sort(np.concatenate([L.joint(1), L.joint(3)])))
    np.testing.assert_array_equal(shaped[:, shaper.inserted()], np.tile([1.0, 1.0, 0.0, 0.0, 0.0, 0.0], (5, 1)))
    assert StateShaper(3, 3).inserted().size == 0
    with pytest.raises(ValueError, match="insert_slot='random' inserts into other dims in every episode"):
        StateShaper(3, 2, "random").inserted()


def test_shaping_works_on_the_swimmers_layout_unchanged():
    """A 5-link swimmer whose hinges 3 and 4 are straight and at rest, those hinges dropped, is a 3-link state;
    shaping it with on-manifold values at slots 3 and 4 gives the 5-link state back, numpy and torch alike."""
    from xdimlib.sim.swimmer import SwimmerEnv, SwimmerLayout

    env = SwimmerEnv(5)
    env.reset(seed=2)
    env.data.qpos[2 + 3:] = 0.0  # hinges 3, 4 (after x, y and the front's angle)
    env.data.qvel[2 + 3:] = 0.0
    five = np.concatenate([env.data.qpos[2:], env.data.qvel]).astype(np.float32)
    big, small = SwimmerLayout(5), SwimmerLayout(3)
    kept = np.concatenate([big.group(g)[:2] for g in big.GROUPS])
    three = np.empty(small.dim, np.float32)
    three[small.common], three[np.concatenate([small.group(g) for g in small.GROUPS])] = five[big.common], five[kept]
    shaper = StateShaper(5, 3, insert_slot=3, insert_value="on-manifold", layout=SwimmerLayout)
    np.testing.assert_array_equal(shaper(three), five)
    np.testing.assert_array_equal(shaper(torch.as_tensor(three)).numpy(), five)
    np.testing.assert_array_equal(shaper.inserted(), np.sort(np.concatenate([big.joint(3), big.joint(4)])))
    with pytest.raises(ValueError, match="insert_slot must be distinct joints in 1..4"):
        resolve_slots(4, 5, 3, SwimmerLayout)  # slots 4 and 5 of a swimmer with four hinges
    with pytest.raises(ValueError, match="expert_joints must be an integer in 3..6"):
        resolve_slots(1, 2, 3, SwimmerLayout)
