"""How ``import xdimlib`` chooses the numerical code paths: what it sets, says, refuses and records."""

import json
import os
import subprocess
import sys

from xdimlib.core import numerics
from xdimlib.pipeline import cache

RECORD = "import xdimlib, json; from xdimlib.core import numerics; print(json.dumps(numerics.record()))"


def python(code: str, **env: str) -> subprocess.CompletedProcess:
    clean = {k: v for k, v in os.environ.items() if k not in (*numerics.PORTABLE_PATHS, *numerics.CLEARED,
                                                               "XDIM_NUMERICS")}
    return subprocess.run([sys.executable, "-c", code], env={**clean, **env}, capture_output=True, text=True,
                          timeout=120, check=False)


def test_this_test_process_runs_the_portable_paths_on_this_cpu():
    if numerics.missing_features():
        assert numerics.label() == "native"
    else:
        record = numerics.record()
        assert record["numerics"] == numerics.PORTABLE_LABEL
        assert (record["mkl_branch"], record["torch_cpu_capability"], record["numpy_features"]) == \
            ("avx2", "AVX2", "X86_V3")


def test_an_environment_asking_for_other_paths_is_named_in_one_line_and_overridden():
    out = python(RECORD, MKL_CBWR="AVX512", NPY_DISABLE_CPU_FEATURES="X86_V4")
    assert out.returncode == 0, out.stderr
    if numerics.missing_features():
        return
    said = [line for line in out.stderr.splitlines() if line.startswith("xdimlib:")]
    assert len(said) == 1 and "MKL_CBWR=AVX512" in said[0] and "NPY_DISABLE_CPU_FEATURES=X86_V4" in said[0]
    assert "XDIM_NUMERICS=native" in said[0]
    assert json.loads(out.stdout)["mkl_branch"] == "avx2"


def test_the_portable_paths_say_nothing_when_nothing_asks_for_others():
    out = python(RECORD)
    assert out.returncode == 0 and "xdimlib:" not in out.stderr, out.stderr


def test_native_keeps_the_environments_paths_and_says_so_in_the_record():
    out = python(RECORD, XDIM_NUMERICS="native", MKL_CBWR="COMPATIBLE")
    record = json.loads(out.stdout)
    assert record["numerics"] == "native" and record["why"] == "XDIM_NUMERICS=native"
    assert record["mkl_branch"] == "compatible" and "xdimlib:" not in out.stderr


def test_a_wrong_numerics_mode_is_one_line_naming_it():
    out = python("import xdimlib", XDIM_NUMERICS="fast")
    assert out.returncode == 2
    assert out.stderr.strip() == "xdimlib: XDIM_NUMERICS='fast' is not one of portable, native"


def test_numpy_imported_before_xdimlib_is_named_where_it_chose_other_loops():
    out = python("import numpy; " + RECORD)
    if numerics.missing_features():
        return
    record = json.loads(out.stdout)
    if record["numpy_features"] == "X86_V3":  # a CPU without AVX-512: numpy's own choice is the portable one
        assert record["numerics"] == numerics.PORTABLE_LABEL and "xdimlib:" not in out.stderr
    else:
        assert record["numerics"] == "native" and "numpy" in record["why"]
        assert f"numpy (loops up to {record['numpy_features']}) loaded before xdimlib" in out.stderr


def test_the_code_paths_are_part_of_every_runs_key():
    spec = {"kind": "expert", "seed": 0}
    assert cache.run_key(spec, numerics.PORTABLE_LABEL) != cache.run_key(spec, "native")
    assert cache.run_key(spec) == cache.run_key(spec, numerics.label())


def test_torch_imported_before_xdimlib_counts_as_native_exactly_where_a_library_chose_other_paths():
    out = python("import torch; " + RECORD)  # torch loads numpy too
    if numerics.missing_features():
        return
    record = json.loads(out.stdout)
    other = (record["torch_cpu_capability"], record["numpy_features"], record["mkl_branch"]) != ("AVX2", "X86_V3", "avx2")
    assert (record["numerics"] == "native") == other
    assert ("loaded before xdimlib" in out.stderr) == other
