"""The CPU kernels a run's arithmetic uses (loat_graph.numerics, ``numerics=native|portable``).

Torch reads the pins once per process, at its first tensor operation, so every check of a pin
runs in a fresh interpreter."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
import torch

from loat_graph.numerics import NUMERICS, PORTABLE_ENV, fingerprint, numerics_state, use_numerics
from loat_graph.validation import SettingError
from tests.test_settings import eval_cfg, one_line_exit_2, train_cfg

REPORT = (
    "import json; from loat_graph.numerics import *; "
    "s = use_numerics({mode!r}); print(json.dumps(dict(s, fingerprint=fingerprint())))"
)


def clean_env() -> dict[str, str]:
    """This process's environment without any pin of its own."""
    return {k: v for k, v in os.environ.items() if k not in PORTABLE_ENV}


def fresh(code: str, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=120,
        env={**clean_env(), **env},
    )


def report(mode: str, **env: str) -> dict:
    p = fresh(REPORT.format(mode=mode), **env)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def pins_apply() -> bool:
    """Where the portable pins change anything: an x86 torch with MKL and SIMD kernels."""
    return torch.backends.mkl.is_available() and numerics_state()["cpu_capability"] != "DEFAULT"


needs_pins = pytest.mark.skipif(not pins_apply(), reason="torch without MKL or SIMD kernels")


def test_fingerprint_is_repeatable_and_leaves_torch_rng_alone():
    torch.manual_seed(3)
    before = torch.random.get_rng_state()
    a, b = fingerprint(), fingerprint()
    assert a == b and len(a) == 16
    assert torch.equal(torch.random.get_rng_state(), before)


def test_unknown_mode_and_an_environment_asking_for_other_kernels_are_refused(monkeypatch):
    with pytest.raises(ValueError, match="numerics: must be one of native, portable"):
        use_numerics("fast")
    monkeypatch.setenv("MKL_CBWR", "AVX2")
    monkeypatch.delenv("ATEN_CPU_CAPABILITY", raising=False)
    with pytest.raises(ValueError, match="MKL_CBWR=AVX2"):
        use_numerics("portable")
    assert "ATEN_CPU_CAPABILITY" not in os.environ  # nothing set when refused
    assert use_numerics("native") == numerics_state()  # native leaves the process as it is


@needs_pins
def test_portable_pins_both_libraries_and_changes_the_rounding():
    native, portable = report("native"), report("portable")
    assert portable["mkl_branch"] == "COMPATIBLE" and portable["cpu_capability"] == "DEFAULT"
    assert native["mkl_branch"] == "OFF" and native["cpu_capability"] != "DEFAULT"
    assert portable["fingerprint"] != native["fingerprint"]
    assert report("portable")["fingerprint"] == portable["fingerprint"]
    # the environment's own pins are honoured and told apart by the fingerprint
    mkl_only = report("native", MKL_CBWR="COMPATIBLE")
    aten_only = report("native", ATEN_CPU_CAPABILITY="default")
    assert mkl_only["mkl_branch"] == "COMPATIBLE" and aten_only["cpu_capability"] == "DEFAULT"
    prints = {native["fingerprint"], mkl_only["fingerprint"], aten_only["fingerprint"]}
    assert len(prints | {portable["fingerprint"]}) == 4


@needs_pins
def test_portable_after_the_first_tensor_operation_is_refused():
    p = fresh(
        "import torch; torch.ones(2, 3) @ torch.ones(3, 2)\n"
        "from loat_graph.numerics import use_numerics; use_numerics('portable')"
    )
    assert p.returncode != 0
    assert "numerics: portable could not be pinned" in p.stderr
    assert "MKL_CBWR=COMPATIBLE ATEN_CPU_CAPABILITY=default" in p.stderr


def test_bad_numerics_setting_names_the_key():
    assert NUMERICS == ("native", "portable")
    assert train_cfg("numerics=portable").numerics == "portable"
    with pytest.raises(SettingError, match="numerics"):
        train_cfg("numerics=fast")
    with pytest.raises(ValueError, match="numerics"):
        eval_cfg("numerics=fast")


@pytest.mark.slow
@needs_pins
def test_a_portable_run_records_its_kernels_and_a_resume_must_keep_them(tmp_path):
    out = tmp_path / "p"
    args = ["-m", "loat_graph.cli.train", "experiment=hoz", "debug=tiny", f"out_dir={out}"]
    args += ["progress=false"]
    clean = clean_env()
    p = subprocess.run(
        [sys.executable, *args, "numerics=portable"],
        capture_output=True,
        text=True,
        timeout=300,
        env=clean,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    host = json.loads((out / "summary.json").read_text())["host"]
    assert host["mkl_branch"] == "COMPATIBLE" and host["cpu_capability"] == "DEFAULT"
    assert host["numerics_fingerprint"] == report("portable")["fingerprint"]
    assert json.loads((out / "config.json").read_text())["numerics"] == "portable"
    before = (out / "last.pt").read_bytes()
    p = subprocess.run(
        [sys.executable, *args, "resume=true", "algo.total_decisions=3000"],
        capture_output=True,
        text=True,
        timeout=300,
        env=clean,
    )
    one_line_exit_2(
        p,
        "loat-train",
        f"{out / 'last.pt'}: numerics: the run was trained with numerics=portable, this resume "
        "asks for numerics=native; resume with the same numerics= or choose another out_dir",
    )
    assert (out / "last.pt").read_bytes() == before


@pytest.mark.slow
@needs_pins
def test_loat_eval_restarts_itself_pinned_and_records_its_kernels(tmp_path):
    out = tmp_path / "e.json"
    clean = clean_env()
    args = ["agent=random", "limit=3", "n_boot=0", "progress=false", f"output={out}"]
    for mode, branch in (("portable", "COMPATIBLE"), ("native", "OFF")):
        p = subprocess.run(
            [sys.executable, "-m", "loat_graph.cli.evaluate", *args, f"numerics={mode}"],
            capture_output=True,
            text=True,
            timeout=300,
            env=clean,
        )
        assert p.returncode == 0, p.stderr[-2000:]
        doc = json.loads(out.read_text())
        assert doc["n"] == 3 and doc["host"]["mkl_branch"] == branch


@pytest.mark.slow
@needs_pins
def test_kernel_sensitivity_ops_finds_the_operations_another_kernel_rounds_differently(tmp_path):
    """scripts/kernel_sensitivity.py --ops: the traced rollout and update of two kernel choices
    run the same operations, and some give other results (empty traces would give none)."""
    from tests.scripts import load_script

    out = tmp_path / "ops.json"
    args = ["--ops", "--experiments", "hoz", "--choices", "native", "mkl_compatible"]
    load_script("kernel_sensitivity").main([*args, "--root", str(tmp_path), "--json", str(out)])
    (row,) = json.loads(out.read_text())["runs"]
    assert row["operations"] > 1000 and 0 < row["differing"] < row["operations"]
    assert row["first"]["op"].startswith("aten.")
