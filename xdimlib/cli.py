"""The ``xdim`` command line (also ``python -m xdimlib``)."""

from __future__ import annotations

import argparse
import dataclasses
import sys


def _bench_envs(args: argparse.Namespace) -> None:
    from .bench import bench_envs, print_envs
    print(f"xdim bench envs: {args.num_envs} envs, {args.joints} joints, median of {args.repeats} repeats")
    print_envs(bench_envs(args.num_envs, args.joints, repeats=args.repeats), args.num_envs)


def _bench_ppo(args: argparse.Namespace) -> None:
    from .bench import bench_ppo, print_ppo
    print(f"xdim bench ppo: {args.joints} joints, {args.steps:,} env steps, median of {args.repeats} repeats")
    print_ppo(bench_ppo(args.joints, args.steps, args.repeats))


def _train_expert(args: argparse.Namespace) -> None:
    from .experiments import expert_config, get_expert
    config = expert_config(args.joints, args.seed, args.budget)
    if args.steps is not None:
        config = dataclasses.replace(config, total_steps=args.steps)
    directory, final = get_expert(config, args.results)
    print(f"expert: {directory}")
    print(f"  100-episode return {final['eval_ret']:.2f} (final distance {final['eval_final_distance']:.3f}, "
          f"success {final['eval_success_rate']:.0%}), best at step {final['best_step']:,} of {final['steps']:,}, "
          f"{final['wall_time_s']:.0f} s")


def _demos(args: argparse.Namespace) -> None:
    from .experiments import expert_config, get_demos
    from .experts import load_demos
    config = expert_config(args.joints, args.seed, args.budget)
    directory = get_demos(config, args.results, args.episodes)
    demos = load_demos(directory)
    print(f"demos: {directory} ({demos.obs.shape[0]} episodes, mean return {demos.meta['mean_return']:.2f})")


def _add_expert_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--joints", type=int, required=True, help="number of joints of the body (2..6)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--budget", default="default", help="budget preset that sets the training steps")
    p.add_argument("--results", default=None, help="results folder (default: $XDIM_RESULTS or results/)")


def build_parser() -> argparse.ArgumentParser:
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

    expert = sub.add_parser("train-expert", help="train (or reuse from the cache) a PPO expert with the true reward")
    _add_expert_args(expert)
    expert.add_argument("--steps", type=int, default=None, help="override the budget's training steps")
    expert.set_defaults(func=_train_expert)

    demos = sub.add_parser("demos", help="roll the cached expert out into demonstrations D_SE")
    _add_expert_args(demos)
    demos.add_argument("--episodes", type=int, default=100)
    demos.set_defaults(func=_demos)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except (ValueError, FileNotFoundError, FloatingPointError) as err:
        print(f"xdim: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
