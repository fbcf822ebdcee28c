import matplotlib.image
import numpy as np
import pandas as pd

from xdimlib import plots


def test_curve_label_names_method_and_joint_pair():
    assert plots.curve_label({"method": "airl+shaping"}) == "AIRL+StateShaping"
    assert plots.curve_label({"method": "gail+common", "expert_joints": 5, "agent_joints": 4}) == \
        "GAIL+common dims (beyond paper), 5 → 4 joints"


def _curves() -> pd.DataFrame:
    rows = []
    for pair in ((3, 2), (4, 3)):
        for seed in range(2):
            for step in (0, 100, 200):
                rows.append({"method": "airl+shaping", "expert_joints": pair[0], "agent_joints": pair[1], "seed": seed,
                             "action_prior": 0.0, "step": step, "ta_eval_return": -12.0 + step / 50 - pair[0],
                             "ta_eval_final_distance": 0.2 - step / 2000, "ref_expert": -4.0, "ref_random": -44.0,
                             "ref_zero": -12.0})
    return pd.DataFrame(rows)


def test_learning_curves_group_by_joint_pair(tmp_path):
    paths = plots.learning_curves(_curves(), tmp_path, "04_table4_joint_counts", "quick", "curves",
                                  ("method", "expert_joints", "agent_joints"))
    assert [p.name for p in paths] == ["curves.png", "curves.pdf"]
    img = matplotlib.image.imread(paths[0])
    assert img.ndim == 3 and float(np.std(img)) > 0.01
