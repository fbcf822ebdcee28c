"""The ``xdim`` command line (also ``python -m xdimlib``)."""

from __future__ import annotations

import argparse
import sys


def _bench_envs(args: argparse.Namespace) -> None:
    from .bench import bench_envs, print_envs
    print(f"xdim bench envs: {args.num_envs} envs, {args.joints} joints, median of {args.repeats} repeats")
    print_envs(bench_envs(args.num_envs, args.joints, repeats=args.repeats), args.num_envs)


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
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except (ValueError, FileNotFoundError) as err:
        print(f"xdim: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
