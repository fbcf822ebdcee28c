"""Tables I–V as Markdown and CSV: our mean ± 95% confidence interval over seeds beside the paper's figure.

The confidence interval is Student's t: mean ± t(0.975, n − 1) · s / √n over the n seeds of a
row (none for n = 1). The paper's numbers appear only in their own "paper" columns.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from ..core.provenance import __version__
from ..imitation.methods import adversarial, method_label
from ..pipeline.runs import safe_ratio

# Student's t quantile t(0.975, df) for df = 1..30 (standard table values); 1.96 beyond.
_T975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145,
         2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048,
         2.045, 2.042]

PAPER_TABLE1 = {  # method: (cumulative reward, imitation rate %)
    "expert": (-4.29, 100.0), "random": (-43.8, 0.0), "gail+cca": (-29.20, 37.0), "airl+cca": (-22.46, 54.0),
    "airl+ae": (-22.91, 52.9), "gail+shaping": (-11.8, 81.0), "airl+shaping": (-11.07, 82.8),
    "gail+shaping+dann": (-12.3, 80.0), "gail+shaping+mmd": (-8.57, 89.1), "airl+shaping+dann": (-40.7, 7.85),
    "airl+shaping+mmd": (-10.20, 85.0),
}
PAPER_TABLE2 = {"1": (-11.07, 82.8), "2": (-12.9, 78.2), "3": (-12.8, 78.5), "random": (-13.3, 77.2)}
PAPER_TABLE3 = {"0.0": (-11.07, 82.8), "fixed-random": (None, None), "random": (-12.1, 80.2)}
"""The paper's Table III lists '0' and 'Random' only (its text also names 'Fix Random')."""
PAPER_TABLE4 = {(3, 2): 82.8, (4, 2): -2.22, (4, 3): 91.2, (5, 2): 87.1, (5, 4): 92.3}


def ci95(values: np.ndarray) -> tuple[float, float]:
    """(mean, half-width of the 95% t interval); half-width NaN for a single value."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return float("nan"), float("nan")
    if len(v) == 1:
        return float(v[0]), float("nan")
    t = _T975[len(v) - 2] if len(v) - 1 <= len(_T975) else 1.96
    return float(v.mean()), float(t * v.std(ddof=1) / math.sqrt(len(v)))


def _fmt(mean: float, half: float, scale: float = 1.0, digits: int = 2) -> str:
    if not math.isfinite(mean):
        return "—"
    if not math.isfinite(half):
        return f"{mean * scale:.{digits}f}"
    return f"{mean * scale:.{digits}f} ± {half * scale:.{digits}f}"


def _paper(x: float | None, digits: int = 2) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


COLUMNS = ["return", "ratio_random", "ratio_zero", "final_distance", "success"]
SOURCE = {"return": "ta_ret", "ratio_random": "ratio_random", "ratio_zero": "ratio_zero",
          "final_distance": "ta_final_distance", "success": "ta_success_rate"}


def summarise(df: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """Mean and CI half-width of each metric per group of ``keys`` (groups keep their first-seen order)."""
    rows = []
    for key, group in df.groupby(keys, sort=False):
        key = key if isinstance(key, tuple) else (key,)
        row = dict(zip(keys, key), seeds=len(group), wall_time_s=float(group["wall_time_s"].mean()))
        for col in COLUMNS:
            row[f"{col}_mean"], row[f"{col}_ci95"] = ci95(group[SOURCE[col]].to_numpy())
        rows.append(row)
    return pd.DataFrame(rows)


def baseline_rows(refs: dict[str, float], joints: int) -> list[dict]:
    """Expert / random / zero-action rows for an agent body, as summarise() rows (their ratios are by definition)."""
    out = []
    for name, label in (("expert", "Expert (PPO, true reward)"), ("random", "Random agent"),
                        ("zero", "Zero action (do nothing)")):
        ret = refs[name]
        out.append({"label": f"{label}, {joints} joints", "action_prior": "—", "negatives": "—", "seeds": 1,
                    "return_mean": ret, "return_ci95": float("nan"),
                    "ratio_random_mean": safe_ratio(ret, refs["expert"], refs["random"], warn=False),
                    "ratio_random_ci95": float("nan"),
                    "ratio_zero_mean": safe_ratio(ret, refs["expert"], refs["zero"], warn=False),
                    "ratio_zero_ci95": float("nan"),
                    "final_distance_mean": refs[f"{name}_final_distance"], "final_distance_ci95": float("nan"),
                    "success_mean": float("nan"), "success_ci95": float("nan"),
                    "paper_key": ("baseline", name) if joints == 2 else None})  # the paper's rows are 2-joint
    return out


RATIO_COLUMNS = {"ratio_random": "Ratio (random) %", "ratio_zero": "Ratio (zero-action) %"}


def render(rows: list[dict], paper: Callable[[dict], tuple[float | None, float | None]], title: str,
           notebook: str, budget: str, out_dir: str | Path, name: str) -> str:
    """Write ``name``.md and ``name``.csv (each starting with a line saying what generated it); return the Markdown."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    header = f"generated by notebooks/{notebook}.ipynb, budget '{budget}', xdimlib {__version__}"
    table = []
    for r in rows:
        p_ret, p_ratio = paper(r)
        table.append({
            "Method": r["label"], "Action prior c": r["action_prior"], "Negatives": r["negatives"],
            "Seeds": r["seeds"],
            "Return": _fmt(r["return_mean"], r["return_ci95"]), "Paper return": _paper(p_ret),
            RATIO_COLUMNS["ratio_random"]: _fmt(r["ratio_random_mean"], r["ratio_random_ci95"], 100, 1),
            "Paper ratio %": _paper(p_ratio, 1),
            RATIO_COLUMNS["ratio_zero"]: _fmt(r["ratio_zero_mean"], r["ratio_zero_ci95"], 100, 1),
            "Final distance": _fmt(r["final_distance_mean"], r["final_distance_ci95"], 1, 3),
            "Success %": _fmt(r["success_mean"], r["success_ci95"], 100, 0),
        })
    md = pd.DataFrame(table)
    lines = [f"<!-- {header} -->", f"**{title}**", "",
             "| " + " | ".join(md.columns) + " |", "|" + "---|" * len(md.columns)]
    lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in md.itertuples(index=False)]
    lines += ["", "Mean ± 95% t-interval over seeds; ratios are eq. (15) with the random agent (the paper's) and "
              "the zero-action policy as baseline; success: final fingertip–target distance < 0.02; "
              "action prior c: −c·Σa² added to the learned reward (0 = pure imitation, as in the paper); "
              "negatives: the discriminator's negatives, sa = the source agent (the paper), ta = the target "
              "agent's own transitions (beyond the paper)."]
    undefined = [c for c in ("ratio_random", "ratio_zero") if any(not math.isfinite(r[f"{c}_mean"]) for r in rows)]
    if undefined:
        lines += ["", "— in " + " and ".join(RATIO_COLUMNS[c] for c in undefined) + ": undefined, since eq. (15) "
                  "needs the expert to beat that baseline (R_expert > R_baseline) and this body's expert does not "
                  "(compare the expert and baseline rows; expected for the quick budget's weak experts)."]
    text = "\n".join(lines) + "\n"
    (out_dir / f"{name}.md").write_text(text)
    csv = pd.DataFrame([{k: v for k, v in r.items() if k != "paper_key"} | dict(zip(("paper_return", "paper_ratio"),
                                                                                    paper(r))) for r in rows])
    with open(out_dir / f"{name}.csv", "w") as f:
        f.write(f"# {header}\n")
        csv.to_csv(f, index=False)
    return text


def read_table_csv(path: str | Path) -> pd.DataFrame:
    """A table CSV written by render() (its first line is the provenance comment)."""
    return pd.read_csv(path, comment="#")


def _shown_negatives(r: dict) -> str:
    """A row's negatives as tables show them: none ('—') for a method without a discriminator (GWIL)."""
    return r["negatives"] if adversarial(r["method"]) else "—"


def _rows(df: pd.DataFrame, keys: list[str], label: Callable[[dict], str], paper_key: Callable[[dict], object]) -> list[dict]:
    rows = summarise(df, keys).to_dict("records")
    for r in rows:
        if "method" in r:
            r["negatives"] = _shown_negatives(r)
        r["label"], r["paper_key"] = label(r), paper_key(r)
    return rows


def table1_rows(df: pd.DataFrame, refs: dict[str, float]) -> list[dict]:
    """Baselines, then one row per (method, action prior), 3 → 2 joints."""
    return baseline_rows(refs, 2) + _rows(df, ["method", "action_prior", "negatives"], lambda r: method_label(r["method"]),
                                          lambda r: r["method"])


def _paper_of(row: dict, table: dict) -> tuple[float | None, float | None]:
    """The paper's (return, ratio) for a row: baselines from Table I's expert/random rows, methods from ``table``."""
    key = row["paper_key"]
    if isinstance(key, tuple) and key[0] == "baseline":
        return PAPER_TABLE1.get(key[1], (None, None))
    return table.get(key, (None, None))


def table1_paper(row: dict) -> tuple[float | None, float | None]:
    return _paper_of(row, PAPER_TABLE1)


def table2_rows(df: pd.DataFrame, refs: dict[str, float]) -> list[dict]:
    return baseline_rows(refs, 2) + _rows(
        df, ["insert_slot", "action_prior", "negatives"],
        lambda r: "Random" if r["insert_slot"] == "random" else f"Joint {r['insert_slot']}",
        lambda r: r["insert_slot"])


def table2_paper(row: dict) -> tuple[float | None, float | None]:
    return _paper_of(row, PAPER_TABLE2)


def table3_rows(df: pd.DataFrame, refs: dict[str, float]) -> list[dict]:
    names = {"0.0": "0", "fixed-random": "Fixed random (one U(0,1) per run)", "random": "Random (U(0,1) per state)",
             "on-manifold": "On-manifold (a joint at θ = 0; beyond paper)"}
    return baseline_rows(refs, 2) + _rows(df, ["insert_value", "action_prior", "negatives"],
                                          lambda r: names.get(r["insert_value"], r["insert_value"]),
                                          lambda r: r["insert_value"])


def table3_paper(row: dict) -> tuple[float | None, float | None]:
    return _paper_of(row, PAPER_TABLE3)


def table4_rows(df: pd.DataFrame, refs_by_joints: dict[int, dict[str, float]]) -> list[dict]:
    """One row per (method, expert joints L, agent joints M, action prior); baselines for every agent body.

    Only AIRL+StateShaping rows carry the paper's figure (its Table IV has no other method)."""
    rows = [r for m in sorted(refs_by_joints) for r in baseline_rows(refs_by_joints[m], m)]
    return rows + _rows(df, ["method", "expert_joints", "agent_joints", "action_prior", "negatives"],
                        lambda r: f"{method_label(r['method'])}, {r['expert_joints']} → {r['agent_joints']} joints",
                        lambda r: (r["expert_joints"], r["agent_joints"]) if r["method"] == "airl+shaping" else None)


def table4_paper(row: dict) -> tuple[float | None, float | None]:
    key = row["paper_key"]
    if key is None:
        return None, None
    if key[0] != "baseline":
        return None, PAPER_TABLE4.get(key)
    return _paper_of(row, {})


TABLE5_KEYS = ["method", "negatives", "insert_value", "expert_joints", "agent_joints", "action_prior"]


def _table5_label(r: dict) -> str:
    value = ", on-manifold shaping" if r["insert_value"] == "on-manifold" else ""
    beyond = r["negatives"] != "sa" or bool(value)
    negatives = f", {r['negatives']} negatives" if r["negatives"] != "—" else ""
    return f"{method_label(r['method'], beyond)}{negatives}{value}, {r['expert_joints']} → {r['agent_joints']} joints"


def table5_rows(df: pd.DataFrame, refs_by_joints: dict[int, dict[str, float]]) -> list[dict]:
    """Table V (beyond the paper): one row per (method, negatives, inserted value, L, M, action prior);
    baselines for every agent body. The paper has no such rows: its columns stay empty."""
    rows = [r for m in sorted(refs_by_joints) for r in baseline_rows(refs_by_joints[m], m)]
    return rows + _rows(df, TABLE5_KEYS, _table5_label, lambda r: None)


def table5_runs(df: pd.DataFrame) -> pd.DataFrame:
    """Every run behind Table V, one line each: its row (labelled as in the table), c, seed, r_z (the
    zero-action ratio), final distance and success, so each mean's spread can be read seed by seed."""
    runs = df.sort_values(["expert_joints", "agent_joints", "method", "negatives", "action_prior", "seed"])
    records = [{**r, "negatives": _shown_negatives(r)} for r in runs.to_dict("records")]
    return pd.DataFrame({"row": [_table5_label(r) for r in records], "c": runs["action_prior"].to_numpy(),
                         "seed": runs["seed"].to_numpy(), "r_z": runs["ratio_zero"].to_numpy(),
                         "final distance": runs["ta_final_distance"].to_numpy(),
                         "success": runs["ta_success_rate"].to_numpy()})


def table5_imitated(df: pd.DataFrame, seen: list[dict[str, float]], expert: dict[str, float],
                    refs: dict[str, float], agent_joints: int) -> pd.DataFrame:
    """What each run's TA imitates (``separability.imitated_views``, aligned with ``df``'s rows) beside its r_z and
    final distance, after the M-joint expert's own line (``separability.expert_views``; '—' in a view it has not)."""
    views = list(seen[0]) if seen else list(expert)
    first = {"row": f"Expert (PPO, true reward), {agent_joints} joints", "seed": "—", "r_z": 1.0,
             "final distance": refs["expert_final_distance"], **{v: expert.get(v, "—") for v in views}}
    records = [{**r, **s, "negatives": _shown_negatives(r)} for r, s in zip(df.to_dict("records"), seen)]
    records.sort(key=lambda r: (r["method"], r["negatives"], r["insert_value"], r["seed"]))
    lines = [{"row": _table5_label(r), "seed": r["seed"], "r_z": r["ratio_zero"],
              "final distance": r["ta_final_distance"], **{v: r[v] for v in views}} for r in records]
    return pd.DataFrame([first, *lines])


def table5_paper(row: dict) -> tuple[float | None, float | None]:
    return table4_paper(row)


def write_frame(df: pd.DataFrame, out_dir: str | Path, name: str, notebook: str, budget: str, title: str,
                digits: int = 3) -> None:
    """A plain results frame as Markdown and CSV, each starting with the line saying what generated it."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    header = f"generated by notebooks/{notebook}.ipynb, budget '{budget}', xdimlib {__version__}"
    cells = [[f"{v:.{digits}f}" if isinstance(v, float) else str(v) for v in row] for row in df.itertuples(index=False)]
    lines = [f"<!-- {header} -->", f"**{title}**", "", "| " + " | ".join(df.columns) + " |",
             "|" + "---|" * len(df.columns)] + ["| " + " | ".join(c) + " |" for c in cells]
    (out_dir / f"{name}.md").write_text("\n".join(lines) + "\n")
    with open(out_dir / f"{name}.csv", "w") as f:
        f.write(f"# {header}\n")
        df.to_csv(f, index=False)
