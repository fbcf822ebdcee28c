"""xdim render: videos of a cached expert's or imitation run's policy; Fig. 1 of an imitation run."""

import imageio.v2 as imageio
import matplotlib.image
import numpy as np
import pytest
from conftest import TINY_BUDGET
from test_envs import _can_render

from xdimlib import cli
from xdimlib.pipeline import runs
from xdimlib.pipeline.grids import imitation_config
from xdimlib.reports import video

pytestmark = pytest.mark.slow


def test_render_an_imitation_run_and_its_expert_and_draw_fig1(tiny_copy, tmp_path, capsys):
    if (why := _can_render()) is not None:
        pytest.skip(why)
    assert cli.main(["imitate", "--budget", TINY_BUDGET, "--method", "gail+common", "--out", str(tiny_copy)]) == 0
    run = runs.imitation_dir(imitation_config(TINY_BUDGET, "gail+common"), TINY_BUDGET, tiny_copy)
    expert = runs.expert_dir(runs.expert_config(3, 0, TINY_BUDGET), tiny_copy)
    assert cli.main(["render", str(run), "--episodes", "2", "--out", str(tmp_path / "ta.mp4")]) == 0
    assert cli.main(["render", str(expert), "--out", str(tmp_path / "expert.gif")]) == 0
    out = capsys.readouterr().out
    assert "(ta, 2 joints, 2 held-out episode(s))" in out and "(expert, 3 joints, 1 held-out episode(s))" in out
    ta, se = imageio.mimread(tmp_path / "ta.mp4"), imageio.mimread(tmp_path / "expert.gif")
    assert len(ta) == 2 * 51 and ta[0].shape == (240, 240, 3) and len(se) == 51
    assert not np.array_equal(ta[0], np.asarray(se[0])[..., :3])  # a 2-link and a 3-link arm
    paths = video.fig1(run, tmp_path / "fig", "test")
    img = matplotlib.image.imread(paths[0])
    assert img.ndim == 3 and min(img.shape[:2]) > 300 and float(np.std(img)) > 0.01
    for bad, words in ((str(tmp_path), "neither a finished expert"), (str(tmp_path / "none"), "does not exist")):
        assert cli.main(["render", bad]) == 2
        assert words in capsys.readouterr().err
    assert cli.main(["render", str(run), "--out", str(tmp_path / "x.avi")]) == 2
    assert "--out must end in .mp4 or .gif" in capsys.readouterr().err


def test_frames_at_a_stride_are_those_of_every_step():
    """``every``: the filmstrips and the swimmer's video render only the frames they show, the same ones."""
    if (why := _can_render()) is not None:
        pytest.skip(why)
    policy = lambda obs: np.full((len(obs), 2), 0.3)  # noqa: E731
    all_frames = video.episode_frames(policy, 2, seed=7, size=64)
    strided = video.episode_frames(policy, 2, seed=7, size=64, every=10)
    assert len(all_frames) == 51 and len(strided) == 6
    np.testing.assert_array_equal(strided, all_frames[::10])
