"""The ``xdim`` command line (also ``python -m xdimlib``)."""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import signal
import sys
from collections.abc import Callable
from pathlib import Path

from .core import budgets, options
from .imitation.ail import NEGATIVES
from .pipeline import parameters
from .sim.shaping import VALUE_NAMES


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors: 'xdim imitate: error: --seed must be …', status 2, no usage dump."""

    def format_help(self) -> str:
        return super().format_help().replace("``", "")  # the docstrings' reST literals, as plain text

    def error(self, message: str) -> None:  # type: ignore[override]
        message = re.sub(r"^argument (\S+): (?=\1)", "", message)  # a rule's message names its flag already
        self.exit(2, f"{self.prog}: error: {message.removeprefix('argument ')} (see {self.prog} --help)\n")


class Version(argparse.Action):
    """``--version``: the version, the commit (asked of git only when printed: a status check takes a while) and
    the numerical code paths."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from .core import numerics
        from .core.provenance import __version__, commit
        print(f"xdim {__version__} (commit {commit()}, numerics {numerics.label()})")
        parser.exit(0)


def rule(check: Callable, flag: str) -> Callable[[str], object]:
    """An argparse ``type`` from an ``options`` rule, its messages naming ``flag``."""
    def parse(text: str) -> object:
        try:
            return check(text, flag)
        except options.OptionError as err:
            raise argparse.ArgumentTypeError(str(err)) from None
    parse.__name__ = flag
    return parse


def _flag_names(message: str, fields: dict[str, str]) -> str:
    """A config's message with its field names written as the flags that set them (where the message names a
    field: 'field=…', 'field must …', 'field needs …')."""
    for field, flag in fields.items():
        message = re.sub(rf"(?<![\w-]){field}(?==| must| needs)", flag, message)
    return message


def _bench_envs(args: argparse.Namespace) -> None:
    from .bench import bench_envs, print_envs
    print(f"xdim bench envs: {args.num_envs} envs, {args.joints} joints, median of {args.repeats} repeats")
    print_envs(bench_envs(args.num_envs, args.joints, repeats=args.repeats), args.num_envs)


def _bench_ppo(args: argparse.Namespace) -> None:
    from .bench import bench_ppo, print_ppo
    print(f"xdim bench ppo: {args.joints} joints, {args.steps:,} env steps, median of {args.repeats} repeats")
    if args.vs == "sb3":
        import importlib.util
        if importlib.util.find_spec("stable_baselines3") is None:
            raise options.OptionError("--vs sb3 needs Stable-Baselines3: .venv/bin/pip install stable-baselines3")
    print_ppo(bench_ppo(args.joints, args.steps, args.repeats, vs_sb3=args.vs == "sb3"))


def _bench_expert(args: argparse.Namespace) -> None:
    import importlib.util
    if importlib.util.find_spec("stable_baselines3") is None:
        raise options.OptionError("xdim bench expert needs Stable-Baselines3: .venv/bin/pip install stable-baselines3")
    from .bench import bench_expert_vs_sb3, print_expert_vs_sb3
    seeds = tuple(range(args.seed, args.seed + args.seeds))
    print(f"xdim bench expert: a {args.links}-link swimmer, {args.steps:,} env steps, seeds "
          f"{', '.join(map(str, seeds))}: our expert trainer beside Stable-Baselines3's PPO, one after the other")
    print_expert_vs_sb3(bench_expert_vs_sb3("swimmer", args.links, args.steps, seeds))


def _bench_cluster(args: argparse.Namespace) -> None:
    from .bench import bench_cluster, print_cluster
    print(f"xdim bench cluster: {args.tasks} runs of {args.steps:,} env steps (gail+common, TA negatives, synthetic "
          f"demos) per sweep, median of {args.repeats} sweeps, clusters started beforehand")
    print_cluster(bench_cluster(args.tasks, args.steps, args.repeats))


def _bench_ail(args: argparse.Namespace) -> None:
    from .bench import bench_ail, print_ail
    print(f"xdim bench ail: {args.method}, {args.steps:,} env steps per agent, median of {args.repeats} repeats")
    print_ail(bench_ail(args.method, args.steps, args.repeats), args.method)


def _expert_config(args: argparse.Namespace, learner: str = "expert"):
    from .learn.experts import LEARNERS
    from .pipeline.runs import expert_config
    family, size = ("reacher", args.joints) if args.links is None else ("swimmer", args.links)
    if learner != "expert" and family != "reacher":
        raise options.OptionError("--learner imitation is the reachers' reference (their imitation learner); "
                                  "a swimmer trains with --learner expert")
    config = expert_config(size, args.seed, args.budget, family)
    config = config if learner == "expert" else dataclasses.replace(config, ppo=LEARNERS[learner])
    return config if args.steps is None else dataclasses.replace(
        config, total_steps=max(args.steps, config.ppo.batch_size))


def _outcome(final: dict) -> str:
    """An expert's outcome beside its return: the reacher's final distance and success, the swimmer's distance."""
    if "eval_forward_distance" in final:
        return f"centre of mass {final['eval_forward_distance']:.2f} forward"
    return f"final distance {final['eval_final_distance']:.3f}, success {final['eval_success_rate']:.0%}"


def _train_expert(args: argparse.Namespace) -> None:
    from .pipeline.runs import expert_dir, get_expert
    config = _expert_config(args, args.learner)
    reused = (expert_dir(config, args.results) / "final.json").exists()
    if args.steps is not None:
        print(f"xdim: --steps makes an expert of {args.steps:,} steps, not budget {args.budget!r}'s: imitation runs "
              "use the budget's experts")
        _steps_note(args.steps, config.ppo.batch_size)
    if args.learner != "expert":
        print("xdim: --learner imitation trains the imitation runs' own learner on the true reward: a reference "
              "for what it reaches without imitating, never an expert imitation runs read")
    directory, final = get_expert(config, args.results, wait=args.wait)
    print(f"expert: {directory}" + (" (reused from the cache)" if reused else ""))
    print(f"  100-episode return {final['eval_ret']:.2f} ({_outcome(final)}), best at step {final['best_step']:,} "
          f"of {final['steps']:,}, {final['wall_time_s']:.0f} s")
    if args.learner != "expert":  # scored as an imitation run is, against the budget's expert of the body
        from .pipeline.runs import reference_scores, safe_ratio
        refs = reference_scores(args.joints, args.budget, args.results, wait=args.wait)
        print(f"  against budget {args.budget!r}'s expert ({refs['expert']:.2f}): imitation ratio "
              f"{safe_ratio(final['eval_ret'], refs['expert'], refs['random']):.1%} (random baseline), "
              f"{safe_ratio(final['eval_ret'], refs['expert'], refs['zero']):.1%} (zero-action baseline)")


def _demos(args: argparse.Namespace) -> None:
    from .learn.experts import load_demos
    from .pipeline.runs import get_demos
    directory = get_demos(_expert_config(args), args.results, args.episodes, wait=args.wait)
    demos = load_demos(directory)
    print(f"demos: {directory} ({demos.obs.shape[0]} episodes, mean return {demos.meta['mean_return']:.2f})")


def _parse_slot(text: str):
    if text == "random":
        return "random"
    try:
        slots = tuple(int(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--insert-slot must be a joint number, a comma list or 'random': {text!r}")
    return slots[0] if len(slots) == 1 else slots


def _parse_value(text: str):
    if text in VALUE_NAMES:
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--insert-value must be a number or one of {', '.join(VALUE_NAMES)}: "
                                         f"{text!r}")


IMITATE_FLAGS = {"expert_joints": "--expert-joints", "agent_joints": "--agent-joints", "insert_slot": "--insert-slot",
                 "insert_value": "--insert-value", "negatives": "--negatives", "attention": "--attention",
                 "action_prior": "--action-prior", "steps": "--steps", "seed": "--seed", "method": "--method"}


def _imitation_config(args: argparse.Namespace):
    """The run's config from the flags, every flag and combination checked (one line naming the flags)."""
    from .imitation.methods import parse_method
    from .pipeline.grids import imitation_config
    method = parse_method(args.method)
    shaping = [flag for flag, value in (("--insert-slot", args.insert_slot), ("--insert-value", args.insert_value))
               if value is not None]
    mean = "mean" if len(shaping) > 1 else "means"
    if shaping and args.expert_joints == args.agent_joints:
        raise options.OptionError(f"{' and '.join(shaping)} {mean} nothing when --expert-joints equals --agent-joints "
                                  f"({args.expert_joints}): nothing is inserted")
    if shaping and not method.extractor.shapes:
        raise options.OptionError(f"{' and '.join(shaping)} {mean} nothing for {args.method}: its extractor "
                                  f"({method.extractor.name}) does not shape states")
    if args.negatives is not None and not method.head.adversarial:
        raise options.OptionError(f"--negatives means nothing for {args.method}: it has no discriminator")
    fields = {"insert_slot": args.insert_slot, "insert_value": args.insert_value, "negatives": args.negatives}
    config = imitation_config(args.budget, args.method, args.seed, expert_joints=args.expert_joints,
                              agent_joints=args.agent_joints, attention=args.attention,
                              action_prior=args.action_prior, **{k: v for k, v in fields.items() if v is not None})
    if args.steps is not None:
        config = dataclasses.replace(config, steps=max(args.steps, config.ppo.batch_size))
    try:
        config.validate()
    except ValueError as err:
        raise options.OptionError(_flag_names(str(err), IMITATE_FLAGS)) from None
    return config


def _steps_note(asked: int, rollout: int, flag: str = "--steps") -> None:
    """Say so when training will round ``asked`` steps up to whole rollouts. Fewer than one rollout is one: the run
    is then the one of ``flag`` = a rollout, bit for bit, and is cached as that run."""
    done = -(-asked // rollout) * rollout
    if asked < rollout:
        print(f"xdim: {flag} {asked:,} is less than one rollout: trains one, {rollout:,} steps (the run of {flag} "
              f"{rollout:,})")
    elif done != asked:
        print(f"xdim: {flag} {asked:,} trains {done:,} steps (whole rollouts of {rollout:,})")


def _experts_note(joints: list[int], budget: str, results: Path | None) -> None:
    """Before any training: which experts a run needs that the cache does not hold, and about how long they take by
    the rate of this machine's finished runs."""
    from .core.budgets import get_budget
    from .core.progress import duration
    from .pipeline.runs import expert_config
    from .pipeline.sweeps import cached_rate, demos_ready
    missing = [j for j in joints if not demos_ready(expert_config(j, 0, budget), results)]
    if not missing:
        print(f"xdim: budget {budget!r}'s experts and demonstrations, from the cache")
        return
    steps = sum(get_budget(budget).expert_steps[j] for j in missing)
    rate = cached_rate(results)
    took = f"≈ {duration(steps / rate)} at this machine's rate" if rate else "time not known: no finished runs yet"
    other = "; add --budget quick to use the quick ones" if budget != "quick" else ""
    bodies = ", ".join(f"{j}-joint" for j in missing)
    print(f"xdim: no {budget}-budget {bodies} expert{'s' if len(missing) > 1 else ''} yet: training "
          f"{'them' if len(missing) > 1 else 'it'} first ({steps:,} env steps, {took}){other}")


def _imitate(args: argparse.Namespace) -> None:
    from .pipeline.runs import finished_imitation, imitation_dir, imitation_inputs, run_imitation
    config = _imitation_config(args)
    results = args.results
    reused = finished_imitation(config, args.budget, results) is not None
    if not reused:
        _experts_note(sorted({*config.source_joints, config.agent_joints}), args.budget, results)
        _steps_note(config.steps if args.steps is None else args.steps, config.ppo.batch_size)
    inputs = imitation_inputs(config, args.budget, results, wait=args.wait)
    final = run_imitation(config, inputs, results, resume=args.resume, wait=args.wait)
    print(f"run: {imitation_dir(config, args.budget, results)}" + (" (reused from the cache)" if reused else ""))
    print(f"  TA return {final['ta_ret']:.2f} (expert {final['ref_expert']:.2f}, zero-action {final['ref_zero']:.2f}, "
          f"random {final['ref_random']:.2f}); imitation ratio {final['ratio_random']:.1%} (random baseline), "
          f"{final['ratio_zero']:.1%} (zero-action baseline); final distance {final['ta_final_distance']:.3f}, "
          f"success {final['ta_success_rate']:.0%}; {final['wall_time_s']:.0f} s")


def _runs(args: argparse.Namespace) -> None:
    import pandas as pd

    from .core.budgets import results_dir
    from .pipeline.runs import catalogue
    table, folder = catalogue(args.results), results_dir(args.results)
    if table.empty:
        print(f"no cached runs in {folder}" + ("" if folder.exists() else " (the folder does not exist)"))
        return
    with pd.option_context("display.max_rows", None, "display.width", 200, "display.max_colwidth", 60):
        print(table.drop(columns="folder" if not args.folders else []).to_string(index=False, float_format="%.3f"))


def _evaluate(args: argparse.Namespace) -> None:
    from .core.storage import read_json
    from .learn.evaluate import EVAL_SEED, evaluate
    from .learn.ppo import policy_fn
    from .pipeline.runs import run_family, safe_ratio, stored_policy
    from .sim.families import get_family
    agent, joints, what = stored_policy(args.folder)
    family = run_family(args.folder)
    if args.views and what != "ta":
        raise ValueError(f"--views needs an imitation run's folder; {args.folder} holds an expert")
    if args.views and family != "reacher":
        raise ValueError(f"--views compares a reacher's fingertip and joints; {args.folder} holds a {family} run")
    score = evaluate(policy_fn(agent), joints, args.episodes, EVAL_SEED, family)
    outcome = _outcome({f"eval_{k}": v for k, v in score.to_dict().items()})
    line = (f"{what}, {joints} {get_family(family).unit}, {args.episodes} held-out episodes: return {score.ret:.2f}, "
            f"{outcome}")
    if what == "ta":  # against the reference scores of TA's body the run was scored with
        final = read_json(args.folder / "final.json")
        line += (f"; imitation ratio {safe_ratio(score.ret, final['ref_expert'], final['ref_random']):.1%} "
                 f"(random baseline), {safe_ratio(score.ret, final['ref_expert'], final['ref_zero']):.1%} "
                 "(zero-action baseline)")
    print(line)
    if args.views:
        from .reports.separability import EPISODES, imitated_views
        seen = imitated_views([args.folder])[0]
        print(f"what TA imitates ({EPISODES} held-out episodes; separability from its source expert's states, 0.5: "
              "none): " + ", ".join(f"{name} {value:.3f}" for name, value in seen.items()))


def _plan(args: argparse.Namespace) -> None:
    from .plan import measure_rates, print_plans
    pipeline = "confirm" if args.confirm else "swimmer" if args.swimmer else "tables"
    print_plans(tuple(args.budget), tuple(args.cores), measure_rates(family="swimmer" if args.swimmer else "reacher"),
                pipeline)


def _render(args: argparse.Namespace) -> None:
    from .pipeline.runs import run_family, stored_policy
    from .reports.video import render
    from .sim.families import get_family
    _, joints, what = stored_policy(args.folder)
    out = args.out or args.folder / f"{what}.mp4"
    if out.suffix not in (".mp4", ".gif"):
        raise options.OptionError(f"--out must end in .mp4 or .gif, got {str(out)!r}")
    unit = get_family(run_family(args.folder)).unit
    print(f"video: {render(args.folder, out, args.episodes)} ({what}, {joints} {unit}, {args.episodes} held-out "
          f"episode(s))")


def _check_figures(args: argparse.Namespace) -> None:
    from .reports.check import check_confirm, check_figures, check_swimmer
    problems = (check_swimmer(args.dir) if args.swimmer else
                check_figures(args.dir) + (check_confirm(args.dir) if args.confirm else []))
    if problems:
        raise ValueError("figures incomplete:\n  " + "\n  ".join(problems))
    if args.swimmer:
        print(f"figures in {args.dir}: the swimmers' tables have all their rows; their learning curves are an image")
        return
    print(f"figures in {args.dir}: every table has all its rows; Fig. 4 and the learning curves are images"
          + ("; the confirmatory tables are whole" if args.confirm else ""))


def _add_expert_args(p: argparse.ArgumentParser) -> None:
    body = p.add_mutually_exclusive_group(required=True)
    body.add_argument("--joints", type=rule(options.joints, "--joints"), help="a reacher of this many joints (2..6)")
    body.add_argument("--links", type=rule(options.links, "--links"), help="a swimmer of this many links (3..6)")
    p.add_argument("--seed", type=rule(options.seed, "--seed"), default=0)
    _add_budget_arg(p, "budget preset that sets the training steps")
    p.add_argument("--steps", type=rule(options.steps, "--steps"), default=None,
                   help="override the budget's training steps")
    _add_results_arg(p, "--results")
    _add_wait_arg(p)


def _add_budget_arg(p: argparse.ArgumentParser, help: str) -> None:
    p.add_argument("--budget", type=rule(budgets.budget, "--budget"), default="default", help=help)


def _add_results_arg(p: argparse.ArgumentParser, *flags: str) -> None:
    p.add_argument(*flags, dest="results", type=rule(options.writable_folder, "/".join(flags)), default=None,
                   help="results folder (default: $XDIM_RESULTS or results/)")


def _add_wait_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--wait", action=argparse.BooleanOptionalAction, default=True,
                   help="wait for another process training the same run, then reuse its result (default: on)")


def _add_bench_args(p: argparse.ArgumentParser, steps: int | None, repeats: int) -> None:
    if steps is not None:
        p.add_argument("--steps", type=rule(options.steps, "--steps"), default=steps)
    p.add_argument("--repeats", type=rule(lambda v, n: options.positive_int(v, n, 1000), "--repeats"),
                   default=repeats)


def build_parser() -> argparse.ArgumentParser:
    from .imitation.methods import method_names
    parser = Parser(prog="xdim", description=__doc__)
    parser.add_argument("--version", action=Version, nargs=0, help="print the version and the git commit, and exit")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    bench = sub.add_parser("bench", help="throughput benchmarks, printed as ratios measured in one run")
    bench_sub = bench.add_subparsers(dest="bench", required=True, parser_class=Parser)
    envs = bench_sub.add_parser("envs", help="raw MuJoCo vs gymnasium vs our single and batched reacher")
    envs.add_argument("--num-envs", type=rule(lambda v, n: options.positive_int(v, n, 4096), "--num-envs"),
                      default=64)
    envs.add_argument("--joints", type=rule(options.joints, "--joints"), default=2)
    _add_bench_args(envs, None, 5)
    envs.set_defaults(func=_bench_envs)
    ppo = bench_sub.add_parser("ppo", help="end-to-end PPO training env-steps/s beside the raw simulator")
    ppo.add_argument("--joints", type=rule(options.joints, "--joints"), default=2)
    _add_bench_args(ppo, 320_000, 3)
    ppo.add_argument("--vs", choices=("sb3",), default=None,
                     help="also measure Stable-Baselines3's PPO in the same run (where it is installed)")
    ppo.set_defaults(func=_bench_ppo)
    ail = bench_sub.add_parser("ail", help="imitation env-steps/s (SA + TA + discriminator) beside plain PPO")
    ail.add_argument("--method", type=rule(parameters.method, "--method"), default="airl+shaping")
    _add_bench_args(ail, 192_000, 3)
    ail.set_defaults(func=_bench_ail)
    expert = bench_sub.add_parser("expert", help="our swimmer expert trainer beside Stable-Baselines3's PPO at the "
                                  "same steps, scored on the same held-out episodes")
    expert.add_argument("--links", type=rule(options.links, "--links"), default=3, help="the swimmer's links (3..6)")
    expert.add_argument("--steps", type=rule(options.steps, "--steps"), default=1_000_000)
    expert.add_argument("--seed", type=rule(options.seed, "--seed"), default=0)
    expert.add_argument("--seeds", type=rule(lambda v, n: options.positive_int(v, n, 100), "--seeds"), default=1)
    expert.set_defaults(func=_bench_expert)
    cluster = bench_sub.add_parser("cluster", help="a sweep's env-steps/s on a Dask LocalCluster of 1 and of 2 workers")
    cluster.add_argument("--tasks", type=rule(lambda v, n: options.positive_int(v, n, 1000), "--tasks"), default=8)
    _add_bench_args(cluster, 32_000, 3)
    cluster.set_defaults(func=_bench_cluster)

    expert = sub.add_parser("train-expert", help="train (or reuse from the cache) a PPO expert with the true reward")
    _add_expert_args(expert)
    expert.add_argument("--learner", choices=("expert", "imitation"), default="expert",
                        help="the experts' PPO settings (default), or the imitation runs' learner's (a reference)")
    expert.set_defaults(func=_train_expert)

    demos = sub.add_parser("demos", help="roll the cached expert out into demonstrations D_SE")
    _add_expert_args(demos)
    demos.add_argument("--episodes", type=rule(lambda v, n: options.positive_int(v, n, 100_000), "--episodes"),
                       default=100)
    demos.set_defaults(func=_demos)

    im = sub.add_parser("imitate", help="one cross-dimension imitation run (cached under the results folder)")
    im.add_argument("--method", type=rule(parameters.method, "--method"), default="airl+shaping",
                    help=f"one of: {', '.join(method_names())}")
    im.add_argument("--expert-joints", type=rule(options.joints, "--expert-joints"), default=3)
    im.add_argument("--agent-joints", type=rule(options.joints, "--agent-joints"), default=2)
    im.add_argument("--insert-slot", type=_parse_slot, default=None,
                    help="1|2|3|...|random, or a comma list (default 1; state shaping only)")
    im.add_argument("--insert-value", type=_parse_value, default=None,
                    help="a number, fixed-random, random or on-manifold (a joint at θ = 0; default 0; state shaping "
                         "only)")
    im.add_argument("--negatives", choices=NEGATIVES, default=None,
                    help="the discriminator's negatives: sa (the paper, default), ta (TA's own transitions) or both")
    im.add_argument("--attention", action="store_true", help="learn the attention vector (eq. 16-17)")
    im.add_argument("--action-prior", type=rule(options.action_prior, "--action-prior"), default=0.0,
                    help="c of the -c*sum(a^2) added to learned rewards")
    im.add_argument("--steps", type=rule(options.steps, "--steps"), default=None,
                    help="env steps per agent (default: the budget's)")
    _add_budget_arg(im, "budget preset of the experts (and of --steps if not given)")
    im.add_argument("--seed", type=rule(options.seed, "--seed"), default=0)
    _add_results_arg(im, "--results", "--out")
    im.add_argument("--resume", action=argparse.BooleanOptionalAction, default=True,
                    help="resume an interrupted run from its checkpoint (default: on)")
    _add_wait_arg(im)
    im.set_defaults(func=_imitate)

    plan = sub.add_parser("plan", help="runs, env steps, core-hours and wall time of the pipeline at a budget, "
                                       "from throughput measured here")
    plan.add_argument("--budget", type=rule(budgets.budget, "--budget"), nargs="+", default=["default", "paper"])
    plan.add_argument("--cores", type=rule(lambda v, n: options.positive_int(v, n, 100_000), "--cores"), nargs="+",
                      default=[2, 16, 128])
    which = plan.add_mutually_exclusive_group()
    which.add_argument("--confirm", action="store_true", help="the confirmatory protocol (./run_all.sh --confirm) "
                       "instead of the tables' pipeline; --budget default is the protocol, quick its smoke test")
    which.add_argument("--swimmer", action="store_true", help="the swimmers' pipeline (./run_all.sh --swimmer), "
                       "measured on swimmers")
    plan.set_defaults(func=_plan)

    cached = sub.add_parser("runs", help="the cached runs: kind, method, bodies, steps, seed, status, r_z")
    _add_results_arg(cached, "--results")
    cached.add_argument("--folders", action="store_true", help="show each run's folder name too")
    cached.set_defaults(func=_runs)

    ev = sub.add_parser("evaluate", help="score a cached expert's or imitation run's policy on held-out episodes")
    ev.add_argument("folder", type=rule(options.existing_folder, "FOLDER"),
                    help="an expert's folder (results/experts/<run>) or an imitation run's (results/imitation/<run>)")
    ev.add_argument("--episodes", type=rule(lambda v, n: options.positive_int(v, n, 10_000), "--episodes"),
                    default=100, help="held-out episodes (default 100, the tables' evaluation)")
    ev.add_argument("--views", action="store_true",
                    help="an imitation run only: also how well a classifier tells TA's states from its source "
                         "expert's, by where the fingertip goes, by how the first M joints move and as the run's "
                         "discriminator reads them")
    ev.set_defaults(func=_evaluate)

    render = sub.add_parser("render", help="a video (MP4 or GIF) of a cached expert's or imitation run's policy")
    render.add_argument("folder", type=rule(options.existing_folder, "FOLDER"),
                        help="an expert's folder (results/experts/<run>) or an imitation run's (results/imitation/<run>)")
    render.add_argument("--episodes", type=rule(lambda v, n: options.positive_int(v, n, 100), "--episodes"), default=1,
                        help="held-out episodes, one after the other (default 1)")
    render.add_argument("--out", type=lambda text: Path(text), default=None,
                        help="FILE.mp4 or FILE.gif (default: <folder>/expert.mp4 or <folder>/ta.mp4)")
    render.set_defaults(func=_render)

    chk = sub.add_parser("check-figures", help="check that every table has all its rows and Fig. 4 is an image")
    chk.add_argument("--dir", type=rule(options.existing_folder, "--dir"), default="figures/quick")
    chk.add_argument("--confirm", action="store_true", help="also the tables and figures of ./run_all.sh --confirm")
    chk.add_argument("--swimmer", action="store_true", help="instead, the tables and figures of ./run_all.sh --swimmer")
    chk.set_defaults(func=_check_figures)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run a command: status 0, 2 for a bad input or a damaged/locked run (one line on stderr, nothing written),
    1 for a file that cannot be written, 130 when interrupted (the run resumes from its last checkpoint)."""
    signal.signal(signal.SIGINT, signal.default_int_handler)  # the imports are done: Ctrl-C is Python's again
    try:
        from .pipeline.cache import RunLockedError
        args = build_parser().parse_args(argv)
    except SystemExit as exit_:  # --help, or a bad flag (its one line already printed)
        return int(exit_.code or 0)
    except KeyboardInterrupt:
        print("xdim: interrupted before any work started", file=sys.stderr)
        return 130
    try:
        args.func(args)
    except (ValueError, FileNotFoundError, FloatingPointError, RunLockedError) as err:
        print(f"xdim: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader of the output stopped (`xdim runs | head`): nothing to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # Python's flush at exit would fail again
        return 0
    except OSError as err:
        print(f"xdim: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as err:  # a run's says where it resumes; a bare one came before any training
        print(f"xdim: {str(err) or 'interrupted before any run started training: nothing to resume'}", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
