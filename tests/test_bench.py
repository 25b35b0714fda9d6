"""The bench summary (harness/analysis/bench.py) from a synthetic pytest-benchmark file: same-run ratios, targets
met or missed, and for a miss the measured cause."""

import json

from harness.analysis.bench import summarize


def _entry(name: str, median: float, **extra) -> dict:
    return {"name": name, "stats": {"median": median}, "extra_info": extra}


def _bench_file(tmp_path, one_seed_step: float, three_seed_step: float):
    entries = [
        _entry("test_matmul_peak", 1e-3, flops=100e6),  # 100 GFLOP/s
        _entry("test_env_step[kinematic]", 50e-6),
        _entry("test_env_step_simulator_calls", 20e-6),
        _entry("test_env_step_in_a_batch_of_5", 150e-6),  # 30 us per env: met
    ]
    for k, step in ((1, one_seed_step), (3, three_seed_step)):
        entries += [
            _entry(f"test_stacked_gradient_step[maddpg-{k}]", step, flops=k * 10e6, stack=k, algo="maddpg"),
            _entry(f"test_stacked_trial[maddpg-{k}]", 1.0, env_steps=1000 * k, update_share=0.6, stack=k, algo="maddpg"),
        ]
    path = tmp_path / "bench.json"
    path.write_text(json.dumps({"machine_info": {"cpu": {"brand_raw": "test CPU", "count": 2}}, "benchmarks": entries}))
    return path


def _row(text: str, target: str) -> list[str]:
    line = next(line for line in text.splitlines() if line.startswith(f"| {target} |"))
    return [cell.strip() for cell in line.strip("|").split("|")]


def test_a_missed_target_names_its_measured_cause_and_a_met_one_none(tmp_path):
    text = summarize(_bench_file(tmp_path, one_seed_step=1e-3, three_seed_step=3.3e-3))
    env = _row(text, "kinematic env steps/s")
    assert env[3] == "no" and env[4] == "its PyBullet calls alone take 20.0 us of the 50.0 us step"
    batch = _row(text, "kinematic env step in a batch of 5 (us per env)")
    assert batch[1] == "30" and batch[3] == "yes" and batch[4] == ""
    throughput = _row(text, "maddpg: throughput of K = 3 over K = 1")
    assert throughput[1] == "3" and throughput[3] == "yes" and throughput[4] == ""  # 3000 steps in 1 s over 1000
    peak = _row(text, "maddpg: stacked update at K = 3, share of the matmul peak")
    # 30 MFLOP in 3.3 ms = 9.1 GFLOP/s of 100; one seed: 10 MFLOP in 1 ms = 10%
    assert peak[1] == "0.0909" and peak[3] == "no"
    assert peak[4] == "a 3-seed step costs 1.10x three 1-seed steps; one seed's step reaches 10% of the peak"


def test_a_missed_throughput_target_names_the_update_cost_and_share(tmp_path):
    path = _bench_file(tmp_path, one_seed_step=1e-3, three_seed_step=3e-3)
    data = json.loads(path.read_text())
    for entry in data["benchmarks"]:
        if entry["name"] == "test_stacked_trial[maddpg-3]":
            entry["stats"]["median"] = 2.0  # 3000 steps in 2 s: 1.5x one seed
    path.write_text(json.dumps(data))
    row = _row(summarize(path), "maddpg: throughput of K = 3 over K = 1")
    assert row[1] == "1.5" and row[3] == "no"
    assert row[4] == "a 3-seed update costs 3.00x a 1-seed one (3x: nothing shared); updates take 60% of the group's time"
