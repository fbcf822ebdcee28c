import io

import matplotlib.image
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from xdimlib.reports import plots


def test_curve_label_names_method_and_joint_pair():
    assert plots.curve_label({"method": "airl+shaping"}) == "AIRL+StateShaping"
    assert plots.curve_label({"method": "gail+common", "expert_joints": 5, "agent_joints": 4}) == \
        "GAIL+common dims (beyond paper; told), 5 → 4 joints"
    assert plots.curve_label({"method": "gail+shaping", "negatives": "ta"}) == \
        "GAIL+StateShaping (beyond paper), negatives ta"
    assert plots.curve_label({"method": "gwil+raw", "negatives": "sa"}) == "GWIL [Fickinger+] (beyond paper)"


def _curves(priors: tuple[float, ...] = (0.0,)) -> pd.DataFrame:
    rows = []
    for prior in priors:
        for pair in ((3, 2), (4, 3)):
            for seed in range(2):
                for step in (0, 100, 200):
                    rows.append({"method": "airl+shaping", "expert_joints": pair[0], "agent_joints": pair[1],
                                 "seed": seed, "action_prior": prior, "step": step,
                                 "ta_eval_return": -12.0 + step / 50 - pair[0] + prior,
                                 "ta_eval_final_distance": 0.2 - step / 2000, "ref_expert": -4.0, "ref_random": -44.0,
                                 "ref_zero": -12.0})
    return pd.DataFrame(rows)


def _drawn_curves(tmp_path, monkeypatch, curves: pd.DataFrame) -> tuple[plt.Figure, list]:
    """The figure learning_curves draws of ``curves``, grouped by method and joint pair, and the files it saves."""
    figures = []
    monkeypatch.setattr(plots.plt, "close", figures.append)
    paths = plots.learning_curves(curves, tmp_path, "04_table4_joint_counts", "quick", "curves",
                                  ("method", "expert_joints", "agent_joints"))
    return figures[0], paths


def _curve_lines(ax: plt.Axes) -> list:
    """A panel's curves, without its reference lines."""
    return [line for line in ax.get_lines() if line.get_color() in plots.OKABE_ITO]


def test_learning_curves_draw_a_panel_per_group_in_each_quantity(tmp_path, monkeypatch):
    fig, paths = _drawn_curves(tmp_path, monkeypatch, _curves())
    assert [p.name for p in paths] == ["curves.png", "curves.pdf"]
    img = matplotlib.image.imread(paths[0])
    assert img.ndim == 3 and float(np.std(img)) > 0.01
    assert [sub.get_suptitle() for sub in fig.subfigs] == [title for _, title in plots.CURVE_QUANTITIES]
    blocks = [sub.axes for sub in fig.subfigs]
    assert [len(axes) for axes in blocks] == [2, 2, 2]  # one panel per joint pair in each quantity
    for axes in blocks:
        assert [ax.get_title().replace("\n", " ") for ax in axes] == [
            "AIRL+StateShaping, 3 → 2 joints", "AIRL+StateShaping, 4 → 3 joints"]
        assert axes[0].get_shared_y_axes().joined(axes[0], axes[1])  # compared at a glance
    (random_32, _), (zero_32, _), (_, distance_43) = blocks
    line = _curve_lines(zero_32)[0]  # 3 → 2, mean over both seeds: (ret − zero) / (expert − zero)
    np.testing.assert_allclose(line.get_xdata(), [0, 100, 200])
    np.testing.assert_allclose(line.get_ydata(), [(-15.0 + s / 50 + 12) / 8 for s in (0, 100, 200)])
    np.testing.assert_allclose(_curve_lines(random_32)[0].get_ydata(),
                               [(-15.0 + s / 50 + 44) / 40 for s in (0, 100, 200)])
    np.testing.assert_allclose(_curve_lines(distance_43)[0].get_ydata(), [0.2, 0.15, 0.1])


def test_learning_curves_mark_the_expert_and_the_zero_action_levels(tmp_path, monkeypatch):
    fig, _ = _drawn_curves(tmp_path, monkeypatch, _curves())
    random, zero, distance = (sub.axes[0] for sub in fig.subfigs)

    def levels(ax):
        return [(line.get_ydata()[0], line.get_linestyle()) for line in ax.get_lines()
                if line.get_color() not in plots.OKABE_ITO]

    assert levels(random) == [(1.0, ":"), (pytest.approx((-12.0 + 44) / 40), "--")]  # the do-nothing policy's ratio
    assert levels(zero) == [(1.0, ":"), (0.0, "--")]
    assert levels(distance) == []


def test_learning_curves_colour_each_action_prior_in_the_okabe_ito_palette(tmp_path, monkeypatch):
    assert sorted(plots.OKABE_ITO) == sorted(("#000000", "#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2",
                                              "#D55E00", "#CC79A7"))  # Okabe & Ito (2008), safe for colour blindness
    fig, _ = _drawn_curves(tmp_path, monkeypatch, _curves(priors=(0.0, 1.0)))
    for ax in fig.axes:
        assert [line.get_color() for line in _curve_lines(ax)] == list(plots.OKABE_ITO[:2])
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert legend == ["action prior c = 0", "action prior c = 1", "expert", "zero action (do nothing)"]
    zero_32 = fig.subfigs[1].axes[0]
    np.testing.assert_allclose(_curve_lines(zero_32)[1].get_ydata() - _curve_lines(zero_32)[0].get_ydata(), 1 / 8)


def test_learning_curves_wrap_many_groups_onto_evenly_filled_rows():
    assert [plots._panel_grid(n) for n in (1, 2, 6, 7, 10, 11, 13)] == [
        (1, 1), (1, 2), (1, 6), (2, 4), (2, 5), (2, 6), (3, 5)]


def test_a_figure_drawn_again_is_the_same_file_byte_for_byte(tmp_path):
    """Both formats, so that a rerun from the cache leaves the committed figures as they are (no date in the PDF)."""
    first = plots.learning_curves(_curves(), tmp_path / "a", "04_table4_joint_counts", "quick", "curves",
                                  ("method", "expert_joints", "agent_joints"))
    second = plots.learning_curves(_curves(), tmp_path / "b", "04_table4_joint_counts", "quick", "curves",
                                   ("method", "expert_joints", "agent_joints"))
    assert [p.read_bytes() for p in first] == [p.read_bytes() for p in second]
    assert b"CreationDate" not in first[1].read_bytes()


def test_a_figure_png_is_stored_in_256_colours(tmp_path):
    from PIL import Image

    def drawn():
        fig, ax = plt.subplots(figsize=(12, 6))
        rng = np.random.default_rng(0)
        for i in range(12):
            ax.fill_between(np.arange(200), rng.normal(size=200) - 1, rng.normal(size=200) + 1 + i, alpha=0.2)
        return fig

    png = plots.save_figure(drawn(), tmp_path, "bands", "caption")[0]
    rgba, reference = tmp_path / "rgba.png", drawn()
    reference.text(0.01, 0.005, "caption", fontsize=6, color="0.4")  # as save_figure puts it
    reference.savefig(rgba, dpi=150, bbox_inches="tight")
    with Image.open(png) as stored, Image.open(rgba) as full:
        assert stored.mode == "P" and len(stored.getpalette()) <= 3 * 256
        assert stored.size == full.size
        difference = np.abs(np.asarray(stored.convert("RGB"), float) - np.asarray(full.convert("RGB"), float))
    assert difference.mean() < 2  # of 255: the same picture
    assert png.stat().st_size < rgba.stat().st_size / 2
    shown = matplotlib.image.imread(png)  # as `xdim check-figures` reads it
    assert shown.ndim == 3 and float(np.std(shown)) > 0.01


def test_a_notebook_shows_a_small_copy_of_a_figure(tmp_path):
    from PIL import Image

    fig, ax = plt.subplots(figsize=(20, 8))
    ax.plot(np.random.default_rng(0).normal(size=(200, 12)))
    png = plots.save_figure(fig, tmp_path, "wide", "caption")[0]
    shown = plots.preview(png)
    with Image.open(io.BytesIO(shown.data)) as small, Image.open(png) as full:
        assert small.width == plots.PREVIEW_WIDTH < full.width
        assert small.height == round(full.height * plots.PREVIEW_WIDTH / full.width)
    assert len(shown.data) < png.stat().st_size / 3


def test_gate_figure_draws_a_row_of_pairs_per_method(tmp_path, monkeypatch):
    figures = []
    monkeypatch.setattr(plots.plt, "close", figures.append)
    rows = [{"method": method, "expert_joints": L, "agent_joints": M, "seed": seed, "step": step,
             "gate[x_f]": 0.9 - open_ * step / 400, "gate[cos θ1]": 0.9 - step / 400}
            for method, open_ in (("gail+gate", 1), ("gail+experts-stepwise-gate", 0))
            for L, M in ((3, 2), (4, 3)) for seed in range(2) for step in (0, 100, 200)]
    plots.gate_figure(pd.DataFrame(rows), tmp_path, "06_table5_beyond_paper", "quick", "gates")
    axes = figures[0].axes
    assert len(axes) == 4  # two methods × two pairs
    assert [ax.get_title() for ax in axes] == ["3 → 2 joints, 2 seed(s)", "4 → 3 joints, 2 seed(s)"] * 2
    assert [sub.get_suptitle() for sub in figures[0].subfigs] == [
        "The gate per state dim: GAIL+StateShaping+learned gate (beyond paper)",
        "The gate per state dim: GAIL+StateShaping+stepwise bounded all-experts gate (beyond paper; several experts)"]
    x_f = [ax.get_lines()[0].get_ydata() for ax in axes]  # each panel: x_f, then cos θ1, then the 0.5 line
    np.testing.assert_allclose(x_f[0], [0.9, 0.65, 0.4])
    np.testing.assert_allclose(x_f[3], [0.9, 0.9, 0.9])
