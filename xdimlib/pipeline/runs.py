"""Runs through the cache: experts and their demonstrations, then imitation runs on resolved inputs.

Getting an imitation run's inputs (:func:`imitation_inputs`: the source expert's demonstrations
D_SE and the reference scores of TA's body, training experts where missing) is a step before the
run; :func:`run_imitation` trains on them and never trains an expert itself.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Iterator
from pathlib import Path

import pandas as pd

from ..core.budgets import Budget, get_budget, results_dir
from ..core.storage import CorruptFileError, load_checkpoint, read_json, read_metrics
from ..imitation.ail import OUTCOMES, AILConfig, AILTrainer, Discriminator
from ..learn.evaluate import EVAL_SEED, SELECT_SEED, baselines, imitation_ratio
from ..learn.experts import (
    DEMO_EPISODES,
    DEMO_SEED,
    FAMILY_EXPERTS,
    Demos,
    ExpertConfig,
    load_demos,
    load_expert,
    load_expert_body,
    make_demos,
    train_expert,
)
from ..learn.ppo import Agent, PPOConfig
from ..learn.runloop import Schedule, train
from ..sim.families import get_family
from .cache import NUMBER, Fields, cached_run, check_final, move_aside, run_dir, run_lock, verified


def evaluation(episodes: int) -> dict:
    """The evaluation settings a run's scores depend on, as its spec records them (part of every run's key):
    ``episodes`` held-out episodes from env seed ``EVAL_SEED``, the selection episodes from ``SELECT_SEED``."""
    return {"episodes": episodes, "seed": EVAL_SEED, "select_seed": SELECT_SEED}


EXPERT_FIELDS: Fields = {"joints": int, "seed": int, "steps": int, "best_step": int, "select_return": NUMBER,
                         "wall_time_s": NUMBER, "eval_ret": NUMBER, "eval_final_distance": NUMBER,
                         "eval_success_rate": NUMBER, "eval_ret_ctrl": NUMBER}
"""A reacher expert's final.json."""
SWIMMER_EXPERT_FIELDS: Fields = {**{k: v for k, v in EXPERT_FIELDS.items() if k not in ("eval_final_distance",
                                                                                      "eval_success_rate")},
                                 "family": str, "eval_ret_forward": NUMBER, "eval_forward_distance": NUMBER}
"""A swimmer expert's final.json (``evaluate.SwimmerScore``'s fields)."""


def expert_fields(family: str) -> Fields:
    """The fields of a ``family`` expert's final.json."""
    return {"reacher": EXPERT_FIELDS, "swimmer": SWIMMER_EXPERT_FIELDS}[get_family(family).name]
IMITATION_FIELDS: Fields = {"method": str, "expert_joints": int, "agent_joints": int,
                            "insert_slot": (int, str, list), "insert_value": (int, float, str), "attention": bool,
                            "action_prior": NUMBER, "negatives": str, "seed": int, "budget": str, "steps": int,
                            "wall_time_s": NUMBER, "ta_ret": NUMBER, "ta_final_distance": NUMBER,
                            "ta_success_rate": NUMBER, "sa_ret": NUMBER, "ratio_random": NUMBER,
                            "ratio_zero": NUMBER, "ref_expert": NUMBER, "ref_random": NUMBER, "ref_zero": NUMBER,
                            "demos_sha256": str}
"""A reacher imitation run's final.json."""
SWIMMER_IMITATION_FIELDS: Fields = {**{k: v for k, v in IMITATION_FIELDS.items() if k not in ("ta_final_distance",
                                                                                           "ta_success_rate")},
                                    "family": str, "ta_forward_distance": NUMBER}
"""A swimmer imitation run's final.json."""


def imitation_fields(family: str) -> Fields:
    """The fields of a ``family`` imitation run's final.json."""
    return {"reacher": IMITATION_FIELDS, "swimmer": SWIMMER_IMITATION_FIELDS}[get_family(family).name]


# --- experts and demonstrations ---------------------------------------------------------------------


def expert_config(joints: int, seed: int = 0, budget: str | Budget = "default",
                  family: str = "reacher") -> ExpertConfig:
    """The budget's expert of the body of size ``joints`` (a reacher's joints, a swimmer's links) in ``family``."""
    joints = get_family(family).check_size(joints, "joints")  # also turns numpy integers into int
    budget = get_budget(budget)
    return ExpertConfig(joints=joints, seed=int(seed), family=family, **FAMILY_EXPERTS[family],
                        total_steps=budget.expert_steps_for(family, joints),
                        eval_episodes=budget.eval_episodes_for(family))


def expert_spec(config: ExpertConfig) -> dict:
    return {"kind": "expert", "expert": config.to_dict(), "evaluation": evaluation(config.eval_episodes)}


def expert_dir(config: ExpertConfig, results: str | Path | None = None) -> Path:
    body = f"j{config.joints}" if config.family == "reacher" else f"{config.family}-l{config.joints}"
    return run_dir(results_dir(results), "experts", f"expert-{body}-s{config.seed}", expert_spec(config))


def get_expert(config: ExpertConfig, results: str | Path | None = None, progress: bool = True,
               wait: bool = True) -> tuple[Path, dict]:
    """The cached expert for ``config`` (trained, or resumed, if needed): its folder and final.json."""
    config.validate()
    directory = expert_dir(config, results)
    final, _ = cached_run(directory, expert_spec(config), lambda d: train_expert(config, d, progress),
                          expert_fields(config.family), wait=wait)
    return directory, final


def demos_dir(config: ExpertConfig, results: str | Path | None = None, episodes: int = DEMO_EPISODES,
              seed: int = DEMO_SEED) -> Path:
    """The folder of the expert's demonstrations on ``seed``'s targets: ``demos-<episodes>`` on the demonstration
    seed every body shares, ``demos-<episodes>-seed<seed>`` on another."""
    return expert_dir(config, results) / (f"demos-{episodes}" + ("" if seed == DEMO_SEED else f"-seed{seed}"))


def get_demos(config: ExpertConfig, results: str | Path | None = None, episodes: int = DEMO_EPISODES,
              progress: bool = True, wait: bool = True, seed: int = DEMO_SEED) -> Path:
    """The cached demonstrations (D_SE) of the expert for ``config`` on ``seed``'s targets; made if missing, remade
    if damaged."""
    directory, _ = get_expert(config, results, progress, wait)
    demos = demos_dir(config, results, episodes, seed)
    with run_lock(directory, wait):
        try:
            load_demos(demos)
        except FileNotFoundError:
            make_demos(directory, demos, episodes, seed)
        except CorruptFileError as err:
            move_aside(demos, str(err), then="remaking them")
            make_demos(directory, demos, episodes, seed)
    return demos


def reference_scores(joints: int, budget: str | Budget, results: str | Path | None = None, wait: bool = True,
                     progress: bool = False, expert_seed: int = 0, family: str = "reacher") -> dict[str, float]:
    """Expert (trained on this body with the true reward; draw ``expert_seed``), random and zero-action returns on
    the evaluation episodes, and each one's outcome (``ail.OUTCOMES``: the reacher's final distance, the swimmer's
    forward distance)."""
    _, final = get_expert(expert_config(joints, expert_seed, budget, family), results, progress=progress, wait=wait)
    base, outcome = baselines(joints, get_budget(budget).eval_episodes_for(family), family=family), OUTCOMES[family]
    return {"expert": final["eval_ret"], "random": base["random"].ret, "zero": base["zero"].ret,
            f"expert_{outcome}": final[f"eval_{outcome}"], f"random_{outcome}": getattr(base["random"], outcome),
            f"zero_{outcome}": getattr(base["zero"], outcome)}


# --- imitation runs -------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ImitationInputs:
    """What an imitation run needs besides its config: the demonstrations it reads and the reference scores of TA's
    body."""

    budget: Budget
    """The budget of the experts these come from (final.json records its name)."""
    sources: dict[int, Demos]
    """The demonstrations of SE and of every other body's expert the method reads, by joints
    (``AILConfig.source_joints``)."""
    refs: dict[str, float]


OWN_DEMOS_STRIDE = 10_000
"""With ``other_demos='own'`` body j is demonstrated on the targets of seed DEMO_SEED + j · OWN_DEMOS_STRIDE (100
episodes each: no two bodies' target sets overlap)."""


def sources(config: AILConfig, budget: str | Budget) -> dict[int, tuple[ExpertConfig, int]]:
    """The demonstrations a run reads, by body (SE's first): the expert of draw ``config.expert_seed`` and the
    demonstration seed, DEMO_SEED for SE and, unless ``config.other_demos`` is 'own', for every other body too."""
    own = config.other_demos == "own"
    return {j: (expert_config(j, config.expert_seed, budget, config.family),
                DEMO_SEED + j * OWN_DEMOS_STRIDE if own and j != config.expert_joints else DEMO_SEED)
            for j in config.source_joints}


def reference_expert(config: AILConfig, budget: str | Budget) -> ExpertConfig:
    """The expert of TA's body whose return eq. (15) scores TA against."""
    return expert_config(config.agent_joints, config.expert_seed, budget, config.family)


def source_keys(config: AILConfig) -> dict[str, int]:
    """The experts whose demonstrations a run reads: final.json's sha256 key of each → its joints."""
    extractor, L, sizes = config.components.extractor, config.expert_joints, get_family(config.family).sizes
    second = extractor.second_joints(L, sizes)
    return {"demos_sha256": L, **({"second_demos_sha256": second} if second else {}),
            **{f"other_demos_sha256_j{j}": j for j in extractor.other_joints(L, config.agent_joints, sizes)}}


def imitation_inputs(config: AILConfig, budget: str | Budget, results: str | Path | None = None,
                     progress: bool = True, wait: bool = True) -> ImitationInputs:
    """Get (training where missing) the source experts' demonstrations and the references of TA's body."""
    demos = {j: load_demos(get_demos(expert, results, progress=progress, wait=wait, seed=seed))
             for j, (expert, seed) in sources(config, budget).items()}
    refs = reference_scores(config.agent_joints, budget, results, wait, progress, config.expert_seed, config.family)
    return ImitationInputs(get_budget(budget), demos, refs)


def _demos_spec(source: tuple[ExpertConfig, int]) -> dict:
    """The identity of a body's demonstrations: its expert's, how many episodes, on which seed."""
    expert, seed = source
    return {"expert": expert_spec(expert), "episodes": DEMO_EPISODES, "seed": seed}


def imitation_spec(config: AILConfig, budget: str | Budget) -> dict:
    """The full identity of an imitation run: its config, its method's constants (where it has any), the experts
    its inputs come from, the evaluation."""
    settings = config.components.settings()
    extractor, L, sizes = config.components.extractor, config.expert_joints, get_family(config.family).sizes
    second, others = extractor.second_joints(L, sizes), extractor.other_joints(L, config.agent_joints, sizes)
    read = sources(config, budget)
    return {"kind": "imitation", "ail": config.to_dict(), **({"method_settings": settings} if settings else {}),
            "demos": _demos_spec(read[L]), **({"second_demos": _demos_spec(read[second])} if second else {}),
            **({"other_demos": {str(j): _demos_spec(read[j]) for j in others}} if others else {}),
            "reference": expert_spec(reference_expert(config, budget)), "evaluation": evaluation(config.eval_episodes)}


def imitation_dir(config: AILConfig, budget: str | Budget, results: str | Path | None = None) -> Path:
    bodies = (f"j{config.expert_joints}to{config.agent_joints}" if config.family == "reacher"
              else f"{config.family}-l{config.expert_joints}to{config.agent_joints}")
    name = f"{config.method}-{bodies}-s{config.seed}"
    return run_dir(results_dir(results), "imitation", name, imitation_spec(config, budget))


def safe_ratio(r_method: float, r_expert: float, r_baseline: float, warn: bool = True) -> float:
    """Eq. (15), or NaN where the expert does not beat the baseline (e.g. quick-budget experts), then with a line
    on stderr unless ``warn`` is False (sweeps: their tables mark each undefined ratio and say why)."""
    try:
        return imitation_ratio(r_method, r_expert, r_baseline)
    except ValueError as err:
        if warn:
            print(f"xdimlib: {err}: ratio undefined (NaN)", file=sys.stderr)
        return float("nan")


def _demos_match(sha256: dict[str, str]):
    """A final.json check: the run was trained on the demonstrations whose arrays have these sha256 (final.json's key
    of each → its sha256)."""
    def check(final: dict) -> None:
        if any(final.get(key) != value for key, value in sha256.items()):
            raise CorruptFileError("the demonstrations changed since this run was trained")
    return check


def run_imitation(config: AILConfig, inputs: ImitationInputs, results: str | Path | None = None,
                  progress: bool = True, wait: bool = True, resume: bool = True,
                  warn_undefined_ratio: bool = True) -> dict:
    """Train (or resume, or reuse) one imitation run on resolved inputs; returns its final.json content.

    ``warn_undefined_ratio``: say on stderr when a ratio is NaN because the expert does not beat that baseline
    (sweeps pass False: the tables they feed mark those ratios and say why, fresh or cached alike)."""
    config.validate()
    directory = imitation_dir(config, inputs.budget, results)
    refs = inputs.refs
    shas = {key: inputs.sources[j].meta["sha256"] for key, j in source_keys(config).items()}

    def finish(trainer: AILTrainer, directory: Path) -> tuple[dict, list[str]]:
        scores, artefacts = trainer.finish(directory)
        c = config.to_dict()
        return ({**{k: c[k] for k in ("method", "family", "expert_joints", "agent_joints", "insert_slot",
                                      "insert_value", "attention", "action_prior", "negatives", "seed") if k in c},
                 "budget": inputs.budget.name, **scores,
                 "ratio_random": safe_ratio(scores["ta_ret"], refs["expert"], refs["random"], warn_undefined_ratio),
                 "ratio_zero": safe_ratio(scores["ta_ret"], refs["expert"], refs["zero"], warn_undefined_ratio),
                 **{f"ref_{k}": v for k, v in refs.items()}, **shas}, artefacts)

    def run(directory: Path) -> dict:
        trainer = AILTrainer(config, inputs.sources)
        schedule = Schedule(config.steps, max(config.steps // config.curve_points, 1),
                            max(config.steps // config.checkpoints, 1))
        return train(trainer, directory, schedule, lambda d: finish(trainer, d),
                     f"{config.method} {config.expert_joints}→{config.agent_joints} s{config.seed}", progress)

    final, _ = cached_run(directory, imitation_spec(config, inputs.budget), run, imitation_fields(config.family),
                          _demos_match(shas), wait, resume)
    return final


def finished_imitation(config: AILConfig, budget: str | Budget, results: str | Path | None = None) -> dict | None:
    """The verified final.json of a finished imitation run, or None.

    Where its demonstrations are missing or damaged the run cannot be checked against them: None,
    and the run folder stays as it is (remaking the demos lets the run verify, or not, next time).
    """
    read = sources(config, budget)
    try:
        shas = {key: read_json(demos_dir(read[j][0], results, seed=read[j][1]) / "demos.json")["sha256"]
                for key, j in source_keys(config).items()}
    except (FileNotFoundError, CorruptFileError, KeyError, TypeError):
        return None
    return verified(imitation_dir(config, budget, results), imitation_fields(config.family), _demos_match(shas))


def _finished_or_raise(config: AILConfig, budget: str, results: str | Path | None) -> dict:
    final = finished_imitation(config, budget, results)
    if final is None:
        raise FileNotFoundError(f"run {imitation_dir(config, budget, results)} has not finished: run the sweep first")
    return final


def expert_env_steps(expert: ExpertConfig, results: str | Path | None = None) -> int:
    """The env steps of a body's expert as a run reads it: its training (from its final.json) and its
    demonstrations (``DEMO_EPISODES`` episodes)."""
    final = read_json(expert_dir(expert, results) / "final.json")
    return int(final["env_steps"]) + DEMO_EPISODES * get_family(expert.family).episode_steps


def load_results(configs: list[AILConfig], budget: str, results: str | Path | None = None) -> pd.DataFrame:
    """One row per finished run of ``configs``: method, joints, slot, value, seed, returns, ratios, distance, …, and
    ``cost_env_steps``: the run's own env steps and those of every expert it reads (``expert_env_steps``)."""
    finals = [_finished_or_raise(c, budget, results) for c in configs]
    read = [[expert for expert, _ in sources(c, budget).values()] for c in configs]
    cost = {expert: expert_env_steps(expert, results) for experts in read for expert in experts}
    return pd.DataFrame([{**final, "insert_slot": str(final["insert_slot"]), "insert_value": str(final["insert_value"]),
                          "expert_seed": c.expert_seed, "other_demos": c.other_demos,
                          "cost_env_steps": int(final["env_steps"]) + sum(cost[e] for e in experts)}
                         for c, final, experts in zip(configs, finals, read)])


def load_curves(configs: list[AILConfig], budget: str, results: str | Path | None = None) -> pd.DataFrame:
    """The metrics CSVs of ``configs`` stacked, with method, seed and the run's reference returns."""
    frames = []
    for c in configs:
        final = _finished_or_raise(c, budget, results)
        df = pd.DataFrame(read_metrics(imitation_dir(c, budget, results) / "metrics.csv"))
        df["method"], df["seed"], df["action_prior"], df["negatives"] = c.method, c.seed, c.action_prior, c.negatives
        df["expert_joints"], df["agent_joints"] = c.expert_joints, c.agent_joints
        for k in ("ref_expert", "ref_random", "ref_zero"):
            df[k] = final[k]
        frames.append(df)
    return pd.concat(frames, ignore_index=True)


# --- the policies and the catalogue of cached runs ---------------------------------------------------------


def set_aside(folder: Path) -> bool:
    """Whether a run folder was moved aside (``.corrupt-N``, ``.restarted-N``)."""
    return ".corrupt-" in folder.name or ".restarted-" in folder.name


def finished_records(results: str | Path | None = None) -> Iterator[tuple[Path, int, dict]]:
    """(final.json's path, the run's env steps, its content) of every finished expert and imitation run in a results
    folder, set-aside folders left out; a record that cannot be read only goes uncounted here (the tables that read
    it name it)."""
    for path in Path(results_dir(results)).glob("*/*/final.json"):
        if set_aside(path.parent):
            continue
        try:
            record = read_json(path)
            yield path, int(record.get("env_steps", record["steps"])), record
        except (CorruptFileError, AttributeError, KeyError, TypeError, ValueError):
            continue


def verified_folder(folder: Path) -> dict:
    """A finished run folder's final.json, checked as the cache checks it (every field, every artefact's sha256,
    config.json), so that what is read from it is the run its key names; CorruptFileError otherwise."""
    final = read_json(folder / "final.json")
    family = final.get("family", "reacher")
    fields = expert_fields(family) if (folder / "best.pt").exists() else imitation_fields(family)
    return check_final(folder, final, fields)


def _imitation_policy(run: Path) -> tuple[Agent, dict]:
    """TA's final policy of a finished imitation run folder, and the run's config (config.json's ``ail``)."""
    verified_folder(run)
    config = read_json(run / "config.json")["ail"]
    layout = get_family(config.get("family", "reacher")).make_layout(int(config["agent_joints"]))
    agent = Agent(layout.dim, layout.num_joints, PPOConfig(**config["ppo"]).hidden)
    try:
        agent.load_state_dict(load_checkpoint(run / "final.pt")["trainer"]["ta"]["agent"])
    except (KeyError, RuntimeError) as err:
        raise CorruptFileError(f"{run / 'final.pt'} does not hold TA's policy: {err}") from None
    return agent, config


def run_family(folder: str | Path) -> str:
    """The task family of a cached run folder (its config.json)."""
    spec = read_json(Path(folder) / "config.json")
    return (spec.get("expert") or spec.get("ail") or {}).get("family", "reacher")


def stored_policy(folder: str | Path) -> tuple[Agent, int, str]:
    """The policy a cached run folder holds: an expert's best (``best.pt``) or an imitation run's TA
    (``final.pt``); with its body's size (joints, or links) and what it is ('expert' or 'ta')."""
    folder = Path(folder)
    if (folder / "final.json").exists() and (folder / "best.pt").exists():
        verified_folder(folder)
        agent, _, size = load_expert_body(folder)
        return agent, size, "expert"
    if (folder / "final.json").exists() and (folder / "final.pt").exists():
        agent, config = _imitation_policy(folder)
        return agent, int(config["agent_joints"]), "ta"
    raise FileNotFoundError(f"{folder} is neither a finished expert (best.pt) nor a finished imitation run (final.pt)")


def imitation_policies(run: str | Path) -> tuple[Agent, Agent, dict]:
    """A finished imitation run's source expert (the one its demonstrations came from), TA's final policy, and the
    run's config."""
    run = Path(run)
    if not (run / "final.json").exists():
        raise FileNotFoundError(f"{run} is not a finished imitation run (no final.json)")
    ta, config = _imitation_policy(run)
    return load_expert(source_expert_dir(run)), ta, config


def imitation_discriminator(run: str | Path) -> Discriminator:
    """A finished imitation run's discriminator as it ended, its feature extractor included."""
    run = Path(run)
    verified_folder(run)
    config = AILConfig.from_dict(read_json(run / "config.json")["ail"])
    se = load_demos(source_expert_dir(run) / f"demos-{DEMO_EPISODES}")
    disc = Discriminator(config, {config.expert_joints: se.obs})
    try:
        disc.load_state_dict(load_checkpoint(run / "final.pt")["trainer"]["disc"])
    except (KeyError, RuntimeError) as err:
        raise CorruptFileError(f"{run / 'final.pt'} does not hold the run's discriminator: {err}") from None
    return disc


def source_expert_dir(run: str | Path) -> Path:
    """The folder of the expert whose demonstrations a finished imitation run imitated (in the same results folder)."""
    run = Path(run)
    config, budget = read_json(run / "config.json")["ail"], read_json(run / "final.json")["budget"]
    return expert_dir(expert_config(config["expert_joints"], config.get("expert_seed", 0), budget,
                                    config.get("family", "reacher")), run.parent.parent)


def catalogue(results: str | Path | None = None) -> pd.DataFrame:
    """Every cached run folder: kind, method, bodies, steps, seed, the settings that tell imitation runs apart
    (``OPTIONS``), status and (finished imitation runs) r_z and the final distance. Status: finished (final.json verified), damaged (final.json does not verify), partial (no
    final.json yet: the step of its last metrics row), or set aside (a ``.corrupt-N`` / ``.restarted-N`` folder)."""
    results, rows = results_dir(results), []
    for kind in ("experts", "imitation"):
        for folder in sorted(p for p in (results / kind).glob("*") if p.is_dir()) if (results / kind).exists() else []:
            spec = read_json(folder / "config.json") if (folder / "config.json").exists() else {}
            config = spec.get("expert") or spec.get("ail") or {}
            family = config.get("family", "reacher")
            fields = expert_fields(family) if kind == "experts" else imitation_fields(family)
            row = {"kind": kind, "folder": folder.name, "method": config.get("method", "PPO (true reward)"),
                   "bodies": (("" if "family" not in config else f"{config['family']} ")
                              + f"{config['expert_joints']} → {config['agent_joints']}" if "agent_joints" in config
                              else f"{config['family']} {config['joints']}" if "family" in config
                              else str(config.get("joints", "?"))),
                   "steps": config.get("steps", config.get("total_steps")), "seed": config.get("seed"),
                   **_options(config), "r_z": float("nan"), "final_distance": float("nan")}
            if set_aside(folder):
                row["status"] = "set aside"
            elif (folder / "final.json").exists():
                try:
                    final = check_final(folder, read_json(folder / "final.json"), fields)
                    row["status"] = "finished"
                    row["r_z"] = final.get("ratio_zero", float("nan"))
                    row["final_distance"] = final.get("ta_final_distance", final.get("eval_final_distance"))
                except CorruptFileError as err:
                    row["status"] = f"damaged: {err}"
            else:
                try:
                    done = read_metrics(folder / "metrics.csv")
                    row["status"] = f"partial (step {int(done[-1]['step']):,})" if done else "partial (no rows)"
                except (FileNotFoundError, CorruptFileError):
                    row["status"] = "partial (no metrics)"
            rows.append(row)
    return pd.DataFrame(rows, columns=["kind", "folder", "method", "bodies", "steps", "seed", *OPTIONS, "status",
                                       "r_z", "final_distance"])


OPTIONS = ("action_prior", "negatives", "insert", "attention", "experts")
"""The catalogue's columns of the settings that tell two imitation runs of one method and bodies apart."""


def _options(config: dict) -> dict[str, object]:
    """An imitation run's settings beside its method (empty cells for an expert)."""
    if "agent_joints" not in config:
        return dict.fromkeys(OPTIONS, "")
    return {"action_prior": f"{config.get('action_prior'):g}", "negatives": config.get("negatives"),
            "insert": f"slot {config.get('insert_slot')}, v {config.get('insert_value')}",
            "attention": "on" if config.get("attention") else "off",
            "experts": f"draw {config.get('expert_seed', 0)}"
                       + (", others on their own targets" if config.get("other_demos") == "own" else "")}
