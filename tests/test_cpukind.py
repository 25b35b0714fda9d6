"""The CPU kind results are keyed by (harness/cpukind.py): the model name alone does not identify the numbers."""

import pandas as pd

from harness.cpukind import LEGACY_KINDS, cpu_kind, cpu_model, recorded_kind, simd_level
from harness.store import RESULTS_DIR

ZEN5 = "model name\t: AMD EPYC\nflags\t\t: fpu sse2 avx2 fma avx512f avx512dq avx512_bf16\n"
ZEN2 = "model name\t: AMD EPYC\nflags\t\t: fpu sse2 avx2 fma\n"


def test_two_machines_with_one_model_name_are_two_kinds_when_their_vector_units_differ():
    assert simd_level(ZEN5) == "AVX-512" and simd_level(ZEN2) == "AVX2"
    assert simd_level("flags\t: fpu sse2 sse4_2\n") == "no AVX2" and simd_level("") == "no AVX2"
    assert simd_level("flags\t: avx2 avx512fp16\n") == "AVX2"  # a flag must match whole, not as a prefix
    assert cpu_kind().startswith(cpu_model() + " (")


def test_a_recorded_kind_wins_and_a_legacy_trial_gets_its_machines_kind():
    assert recorded_kind({"cpu": "AMD EPYC", "cpu_kind": "AMD EPYC (AVX-512)"}) == "AMD EPYC (AVX-512)"
    assert recorded_kind({"cpu": "AMD EPYC"}) == "AMD EPYC (AVX2)"
    assert recorded_kind({"cpu": "AMD EPYC", "cpu_kind": float("nan")}) == "AMD EPYC (AVX2)"  # a table's missing cell
    assert recorded_kind({"cpu": "Some CPU"}) == "Some CPU (unknown)"  # never guessed to be this machine's kind


def test_every_committed_reference_is_keyed_by_a_kind_not_a_bare_model_name():
    import json

    guard = pd.read_parquet(RESULTS_DIR / "reference" / "reproduction_guard.parquet")
    baseline = json.loads((RESULTS_DIR / "baselines" / "smoke.json").read_text())
    listed = (RESULTS_DIR / "reference" / "figures_cpus.txt").read_text().splitlines()
    keys = set(guard["cpu"]) | set(baseline["cpus"]) | {line for line in listed if line and not line.startswith("#")}
    assert keys and not keys & set(LEGACY_KINDS)
    assert all(key.endswith(("(AVX-512)", "(AVX2)", "(no AVX2)")) for key in keys)
