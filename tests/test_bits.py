"""The same bits on any x86-64 CPU with AVX2: a MuJoCo rollout, a short expert and a short imitation run against
the sha256s committed in ``tests/golden/bits.json``, on whatever machine runs the tests; and the expert again under
environments that ask the libraries for other code paths (stand-ins for CPUs whose libraries would pick them).

``python tests/test_bits.py --record`` writes the golden file anew (after a change that changes results, with the
``RESULTS_SCHEMA`` bump); ``python tests/test_bits.py --settings`` prints the expert's hash under every setting.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

GOLDEN = Path(__file__).parent / "golden" / "bits.json"
EXPERT = ["train-expert", "--joints", "2", "--budget", "quick", "--steps", "51200", "--seed", "0"]
EXPERT_SHORT = [*EXPERT[:6], "12800", *EXPERT[7:]]
"""Four updates of the same expert: what the environments below are checked with, to keep the suite short."""
IMITATION = """
import sys
sys.path.insert(0, {tests!r})
from conftest import register_tiny_budget
register_tiny_budget()
from xdimlib.imitation.ail import AILConfig
from xdimlib.pipeline import runs
config = AILConfig(method="gail+common", negatives="ta", expert_joints=3, agent_joints=2, action_prior=1.0,
                   steps=6400, seed=0)
runs.run_imitation(config, runs.imitation_inputs(config, "tiny", {results!r}, progress=False), {results!r},
                   progress=False)
"""
SETTINGS = {  # what the environment asks for: the stand-ins for other CPUs, and numpy's AVX2 loops
    "as-is": {},
    "MKL_CBWR=AVX512": {"MKL_CBWR": "AVX512"},
    "MKL_CBWR=COMPATIBLE ATEN_CPU_CAPABILITY=avx512": {"MKL_CBWR": "COMPATIBLE", "ATEN_CPU_CAPABILITY": "avx512"},
    "MKL_ENABLE_INSTRUCTIONS=AVX2 ATEN_CPU_CAPABILITY=avx2 ONEDNN_MAX_CPU_ISA=AVX2": {
        "MKL_ENABLE_INSTRUCTIONS": "AVX2", "ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2"},
    "NPY_DISABLE_CPU_FEATURES=X86_V4 AVX512_ICL AVX512_SPR": {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"},
    "GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX512F,...": {  # glibc's own ifunc choices as on a CPU without AVX-512
        "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX512F,-AVX512CD,-AVX512BW,-AVX512DQ,-AVX512VL"},
}


def pt_sha256(folder: Path) -> str:
    """sha256 over the sha256s of every ``.pt`` file under ``folder``, in path order."""
    files = sorted(folder.rglob("*.pt"))
    assert files, f"no .pt files under {folder}"
    return hashlib.sha256("".join(f"{p.relative_to(folder)}:{hashlib.sha256(p.read_bytes()).hexdigest()}\n"
                                  for p in files).encode()).hexdigest()


def rollout_sha256() -> str:
    """A 3-joint reacher's states over 500 steps of seeded random controls, straight from ``mujoco.rollout``."""
    import mujoco
    import mujoco.rollout
    import numpy as np

    from xdimlib.sim.envs import ReacherEnv
    model = ReacherEnv(3).model
    data = mujoco.MjData(model)
    initial = np.zeros((1, mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)))
    controls = np.random.default_rng(0).uniform(-1, 1, size=(1, 500, model.nu))
    states, _ = mujoco.rollout.rollout(model, data, initial, controls)
    return hashlib.sha256(np.ascontiguousarray(states).tobytes()).hexdigest()


def env_for(setting: dict[str, str]) -> dict[str, str]:
    """This process's environment without what ``import xdimlib`` set in it, plus ``setting``."""
    from xdimlib.core import numerics
    ours = {"XDIM_NUMERICS", *numerics.PORTABLE_PATHS, *numerics.CLEARED}
    return {**{k: v for k, v in os.environ.items() if k not in ours}, **setting}


def expert_sha256(setting: dict[str, str], command: list[str] = EXPERT) -> str:
    with tempfile.TemporaryDirectory() as results:
        subprocess.run([sys.executable, "-m", "xdimlib", *command, "--results", results], env=env_for(setting),
                       check=True, capture_output=True, text=True, timeout=600)
        return pt_sha256(Path(results))


def imitation_sha256() -> str:
    with tempfile.TemporaryDirectory() as results:
        code = IMITATION.format(tests=str(Path(__file__).parent), results=results)
        subprocess.run([sys.executable, "-c", code], env=env_for({}), check=True, capture_output=True, text=True,
                       timeout=600)
        return pt_sha256(Path(results))


def here() -> dict[str, str]:
    from xdimlib.core.provenance import machine
    return {k: v for k, v in machine().items() if k != "platform"}


def golden() -> dict:
    return json.loads(GOLDEN.read_text())


def check(name: str, found: str) -> None:
    recorded = golden()
    assert found == recorded[name], (
        f"{name}: sha256 {found[:12]}… on {here()}, but {recorded[name][:12]}… recorded on {recorded['machine']}")


@pytest.fixture(autouse=True)
def portable_here():
    from xdimlib.core import numerics
    if numerics.label() != numerics.PORTABLE_LABEL:
        pytest.skip(f"this process runs native code paths ({here()}): the golden bits hold on the portable ones")


def test_a_mujoco_rollout_has_the_recorded_bits():
    check("mujoco_rollout", rollout_sha256())


def test_a_short_expert_has_the_recorded_bits():
    check("expert", expert_sha256({}))


def test_a_short_imitation_run_has_the_recorded_bits():
    check("imitation", imitation_sha256())


@pytest.mark.slow
@pytest.mark.parametrize("setting", [s for s in SETTINGS if s != "as-is"])
def test_an_environment_asking_for_other_code_paths_leaves_the_expert_bits_as_recorded(setting):
    check("expert_short", expert_sha256(SETTINGS[setting], EXPERT_SHORT))


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    import xdimlib  # noqa: F401  (the portable code paths)
    if sys.argv[1:] == ["--record"]:
        GOLDEN.write_text(json.dumps({"machine": here(), "mujoco_rollout": rollout_sha256(),
                                      "expert": expert_sha256({}), "expert_short": expert_sha256({}, EXPERT_SHORT),
                                      "imitation": imitation_sha256()}, indent=1) + "\n")
        print(GOLDEN.read_text())
    elif sys.argv[1:] == ["--settings"]:
        for name, setting in SETTINGS.items():
            for numerics in ("portable", "native"):
                print(f"{numerics:8}  {name:80}  {expert_sha256({**setting, 'XDIM_NUMERICS': numerics})[:12]}",
                      flush=True)
    else:
        sys.exit("usage: python tests/test_bits.py --record | --settings")
