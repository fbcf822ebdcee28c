import numpy as np
import pytest

from xdimlib.learn.evaluate import baselines, evaluate, imitation_ratio, random_policy, zero_policy


def test_imitation_ratio_eq15():
    assert imitation_ratio(-4.29, -4.29, -43.8) == pytest.approx(1.0)
    assert imitation_ratio(-43.8, -4.29, -43.8) == pytest.approx(0.0)
    assert imitation_ratio(-11.07, -4.29, -43.8) == pytest.approx((-11.07 + 43.8) / (-4.29 + 43.8))
    with pytest.raises(ValueError, match="R_expert > R_baseline"):
        imitation_ratio(-5.0, -10.0, -4.0)


def test_fixed_seeds_score_methods_on_the_same_targets():
    a = evaluate(zero_policy(2), 2, episodes=20)
    b = evaluate(zero_policy(2), 2, episodes=20)
    assert a == b
    assert evaluate(zero_policy(2), 2, episodes=20, seed=5) != a


def test_baselines_on_two_joints():
    scores = baselines(2)
    zero, rand = scores["zero"], scores["random"]
    assert zero.ret_ctrl == 0.0
    assert zero.ret == pytest.approx(zero.ret_dist)
    assert rand.ret < zero.ret  # random actions pay ≈ 33 in control cost alone
    assert -40 < rand.ret_ctrl < -25
    assert rand.success_rate < 0.1 and zero.success_rate < 0.1 and zero.final_distance > 0.05


def test_return_splits_into_distance_and_control():
    s = evaluate(random_policy(3, seed=1), 3, episodes=10)
    assert s.ret == pytest.approx(s.ret_dist + s.ret_ctrl)
    assert s.episodes == 10


def test_policy_actions_are_clipped():
    big = evaluate(lambda obs: np.full((obs.shape[0], 2), 5.0), 2, episodes=5)
    one = evaluate(lambda obs: np.ones((obs.shape[0], 2)), 2, episodes=5)
    assert big == one


@pytest.mark.parametrize("bad, kind", [(np.nan, "nan"), (-np.inf, "-inf")])
def test_a_non_finite_policy_is_refused_not_clipped(bad, kind):
    with pytest.raises(ValueError, match=rf"non-finite values \({kind}\) at env 0, joint 1 and 9 more entries"):
        evaluate(lambda obs: np.full((obs.shape[0], 2), bad), 2, episodes=5)
