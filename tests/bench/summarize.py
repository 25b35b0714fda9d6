"""Turns a pytest-benchmark JSON file into a Markdown summary: medians, same-run ratios, achieved GFLOP/s.

    python tests/bench/summarize.py results/bench/DATE-HOST.json > results/bench/DATE-HOST.md
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def summarize(path: Path) -> str:
    data = json.loads(Path(path).read_text())
    by_name = {b["name"]: b for b in data["benchmarks"]}
    median = {name: b["stats"]["median"] for name, b in by_name.items()}
    machine = data["machine_info"]
    lines = [
        f"# Benchmarks {path.stem}",
        "",
        f"CPU: {machine.get('cpu', {}).get('brand_raw', machine.get('processor', '?'))}; {machine.get('cpu', {}).get('count', '?')} cores; "
        "1 torch thread; OMP/MKL threads 1 (Makefile). Medians.",
        "",
        "| benchmark | median | ops/s |",
        "|---|---|---|",
    ]
    for name, b in by_name.items():
        lines.append(f"| {name} | {b['stats']['median'] * 1e6:.1f} us | {1 / b['stats']['median']:.0f} |")
    peak_name = "test_matmul_peak"
    lines += ["", "## Ratios and rates measured in this run", ""]
    if peak_name in by_name:
        peak = by_name[peak_name]["extra_info"]["flops"] / median[peak_name] / 1e9
        lines.append(f"- fp32 matmul peak (512^3, 1 thread): {peak:.1f} GFLOP/s")
        for name, b in by_name.items():
            flops = b["extra_info"].get("flops")
            if flops and name != peak_name:
                rate = flops / median[name] / 1e9
                lines.append(f"- {name}: {flops / 1e6:.1f} MFLOP per step, {rate:.1f} GFLOP/s = {rate / peak:.0%} of the matmul peak")
    pairs = [
        ("6-agent critic, stacked vs loop (speed-up)", "test_six_agent_critic_stacked_vs_loop[loop]", "test_six_agent_critic_stacked_vs_loop[stacked]"),
        ("CD-MADDPG update / MADDPG update (cost ratio)", "test_learner_update[cd_maddpg]", "test_learner_update[maddpg]"),
    ]
    for title, a, b in pairs:
        if a in median and b in median:
            lines.append(f"- {title}: {median[a] / median[b]:.2f}")
    if "test_per_sample_256" in median and "test_per_update_256" in median:
        lines.append(f"- PER sample 256 + update 256 at capacity 2^20: {(median['test_per_sample_256'] + median['test_per_update_256']) * 1e3:.3f} ms")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(summarize(Path(sys.argv[1])), end="")
