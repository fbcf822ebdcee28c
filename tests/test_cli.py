import subprocess
import sys

from xdimlib.cli import build_parser


def test_python_dash_m_lists_subcommands():
    out = subprocess.run([sys.executable, "-m", "xdimlib", "--help"], capture_output=True, text=True, check=True)
    assert "bench" in out.stdout


def test_bench_envs_parses():
    args = build_parser().parse_args(["bench", "envs", "--num-envs", "8"])
    assert args.num_envs == 8 and args.func.__name__ == "_bench_envs"
