"""xdim video: MP4s of a finished run's target agent and its source expert, and Fig. 1."""

import imageio.v2 as imageio
import matplotlib.image
import numpy as np
import pytest

from conftest import TINY_BUDGET
from test_envs import _can_render
from xdimlib import cli, runs
from xdimlib.grids import imitation_config

pytestmark = pytest.mark.slow


def test_video_records_both_bodies_on_one_target_and_draws_fig1(tiny_copy, tmp_path, capsys):
    if (why := _can_render()) is not None:
        pytest.skip(why)
    assert cli.main(["imitate", "--budget", TINY_BUDGET, "--method", "gail+common", "--out", str(tiny_copy)]) == 0
    run = runs.imitation_dir(imitation_config(TINY_BUDGET, "gail+common"), TINY_BUDGET, tiny_copy)
    assert cli.main(["video", "--run", str(run), "--episodes", "2", "--out", str(tmp_path / "v")]) == 0
    out = capsys.readouterr().out
    for name in ("expert-0", "ta-0", "expert-1", "ta-1"):
        frames = imageio.mimread(tmp_path / "v" / f"{name}.mp4")
        assert len(frames) == 51 and frames[0].shape == (240, 240, 3) and f"{name}.mp4" in out
    first = [imageio.mimread(tmp_path / "v" / f"{n}-0.mp4")[0] for n in ("expert", "ta")]
    assert not np.array_equal(first[0], first[1])  # two bodies (3 and 2 links) on the same target
    img = matplotlib.image.imread(tmp_path / "v" / "fig1_imitation.png")
    assert img.ndim == 3 and min(img.shape[:2]) > 300 and float(np.std(img)) > 0.01
    assert cli.main(["video", "--run", str(tmp_path)]) == 2  # not a finished run: one line, status 2
    assert "is not a finished imitation run" in capsys.readouterr().err
