"""The ``xdim`` command line (also ``python -m xdimlib``)."""

from __future__ import annotations

import argparse
import dataclasses
import sys

from .ail import NEGATIVES
from .shaping import VALUE_NAMES


def _bench_envs(args: argparse.Namespace) -> None:
    from .bench import bench_envs, print_envs
    print(f"xdim bench envs: {args.num_envs} envs, {args.joints} joints, median of {args.repeats} repeats")
    print_envs(bench_envs(args.num_envs, args.joints, repeats=args.repeats), args.num_envs)


def _bench_ppo(args: argparse.Namespace) -> None:
    from .bench import bench_ppo, print_ppo
    print(f"xdim bench ppo: {args.joints} joints, {args.steps:,} env steps, median of {args.repeats} repeats")
    print_ppo(bench_ppo(args.joints, args.steps, args.repeats))


def _bench_ail(args: argparse.Namespace) -> None:
    from .bench import bench_ail, print_ail
    print(f"xdim bench ail: {args.method}, {args.steps:,} env steps per agent, median of {args.repeats} repeats")
    print_ail(bench_ail(args.method, args.steps, args.repeats), args.method)


def _expert_config(args: argparse.Namespace):
    from .runs import expert_config
    config = expert_config(args.joints, args.seed, args.budget)
    return config if args.steps is None else dataclasses.replace(config, total_steps=args.steps)


def _train_expert(args: argparse.Namespace) -> None:
    from .runs import get_expert
    directory, final = get_expert(_expert_config(args), args.results, wait=args.wait)
    print(f"expert: {directory}")
    print(f"  100-episode return {final['eval_ret']:.2f} (final distance {final['eval_final_distance']:.3f}, "
          f"success {final['eval_success_rate']:.0%}), best at step {final['best_step']:,} of {final['steps']:,}, "
          f"{final['wall_time_s']:.0f} s")


def _demos(args: argparse.Namespace) -> None:
    from .experts import load_demos
    from .runs import get_demos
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


def _imitate(args: argparse.Namespace) -> None:
    from .grids import imitation_config
    from .runs import imitation_dir, imitation_inputs, run_imitation
    config = imitation_config(args.budget, args.method, args.seed, expert_joints=args.expert_joints,
                              agent_joints=args.agent_joints, insert_slot=args.insert_slot,
                              insert_value=args.insert_value, attention=args.attention, negatives=args.negatives,
                              action_prior=args.action_prior)
    if args.steps is not None:
        config = dataclasses.replace(config, steps=args.steps)
    config.validate()
    results = args.out
    inputs = imitation_inputs(config, args.budget, results, wait=args.wait)
    final = run_imitation(config, inputs, results, resume=args.resume, wait=args.wait)
    print(f"run: {imitation_dir(config, args.budget, results)}")
    print(f"  TA return {final['ta_ret']:.2f} (expert {final['ref_expert']:.2f}, zero-action {final['ref_zero']:.2f}, "
          f"random {final['ref_random']:.2f}); imitation ratio {final['ratio_random']:.1%} (random baseline), "
          f"{final['ratio_zero']:.1%} (zero-action baseline); final distance {final['ta_final_distance']:.3f}, "
          f"success {final['ta_success_rate']:.0%}; {final['wall_time_s']:.0f} s")


def _check_figures(args: argparse.Namespace) -> None:
    from .check import check_figures
    problems = check_figures(args.dir)
    if problems:
        raise ValueError("figures incomplete:\n  " + "\n  ".join(problems))
    print(f"figures in {args.dir}: every table has all its rows; Fig. 4 and the learning curves are images")


def _add_expert_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--joints", type=int, required=True, help="number of joints of the body (2..6)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--budget", default="default", help="budget preset that sets the training steps")
    p.add_argument("--steps", type=int, default=None, help="override the budget's training steps")
    p.add_argument("--results", default=None, help="results folder (default: $XDIM_RESULTS or results/)")
    _add_wait_arg(p)


def _add_wait_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--wait", action=argparse.BooleanOptionalAction, default=True,
                   help="wait for another process training the same run, then reuse its result (default: on)")


def build_parser() -> argparse.ArgumentParser:
    from .methods import method_names
    parser = argparse.ArgumentParser(prog="xdim", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    bench = sub.add_parser("bench", help="throughput benchmarks, printed as ratios measured in one run")
    bench_sub = bench.add_subparsers(dest="bench", required=True)
    envs = bench_sub.add_parser("envs", help="raw MuJoCo vs gymnasium vs our single and batched reacher")
    envs.add_argument("--num-envs", type=int, default=64)
    envs.add_argument("--joints", type=int, default=2)
    envs.add_argument("--repeats", type=int, default=5)
    envs.set_defaults(func=_bench_envs)
    ppo = bench_sub.add_parser("ppo", help="end-to-end PPO training env-steps/s beside the raw simulator")
    ppo.add_argument("--joints", type=int, default=2)
    ppo.add_argument("--steps", type=int, default=320_000)
    ppo.add_argument("--repeats", type=int, default=3)
    ppo.set_defaults(func=_bench_ppo)
    ail = bench_sub.add_parser("ail", help="imitation env-steps/s (SA + TA + discriminator) beside plain PPO")
    ail.add_argument("--method", default="airl+shaping")
    ail.add_argument("--steps", type=int, default=192_000)
    ail.add_argument("--repeats", type=int, default=3)
    ail.set_defaults(func=_bench_ail)

    expert = sub.add_parser("train-expert", help="train (or reuse from the cache) a PPO expert with the true reward")
    _add_expert_args(expert)
    expert.set_defaults(func=_train_expert)

    demos = sub.add_parser("demos", help="roll the cached expert out into demonstrations D_SE")
    _add_expert_args(demos)
    demos.add_argument("--episodes", type=int, default=100)
    demos.set_defaults(func=_demos)

    im = sub.add_parser("imitate", help="one cross-dimension imitation run (cached under the results folder)")
    im.add_argument("--method", default="airl+shaping", help=f"one of: {', '.join(method_names())}")
    im.add_argument("--expert-joints", type=int, default=3)
    im.add_argument("--agent-joints", type=int, default=2)
    im.add_argument("--insert-slot", type=_parse_slot, default=1, help="1|2|3|...|random, or a comma list")
    im.add_argument("--insert-value", type=_parse_value, default=0.0,
                    help="a number, fixed-random, random or on-manifold (a joint at θ = 0)")
    im.add_argument("--negatives", choices=NEGATIVES, default="sa",
                    help="the discriminator's negatives: sa (the paper), ta (TA's own transitions) or both")
    im.add_argument("--attention", action="store_true", help="learn the attention vector (eq. 16-17)")
    im.add_argument("--action-prior", type=float, default=0.0, help="c of the -c*sum(a^2) added to learned rewards")
    im.add_argument("--steps", type=int, default=None, help="env steps per agent (default: the budget's)")
    im.add_argument("--budget", default="default", help="budget preset of the experts (and of --steps if not given)")
    im.add_argument("--seed", type=int, default=0)
    im.add_argument("--out", default=None, help="results folder (default: $XDIM_RESULTS or results/)")
    im.add_argument("--resume", action=argparse.BooleanOptionalAction, default=True,
                    help="resume an interrupted run from its checkpoint (default: on)")
    _add_wait_arg(im)
    im.set_defaults(func=_imitate)

    chk = sub.add_parser("check-figures", help="check that every table has all its rows and Fig. 4 is an image")
    chk.add_argument("--dir", default="figures/quick")
    chk.set_defaults(func=_check_figures)
    return parser


def main(argv: list[str] | None = None) -> int:
    from .cache import RunLockedError
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except (ValueError, FileNotFoundError, FloatingPointError, RunLockedError) as err:
        print(f"xdim: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
