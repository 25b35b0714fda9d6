"""Turns a pytest-benchmark JSON file into a Markdown summary: medians, same-run ratios, achieved GFLOP/s.

python -m harness.analysis.bench results/bench/DATE-HOST.json > results/bench/DATE-HOST.md
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def _duration(seconds: float) -> str:
    """A median in the unit that reads best: us below a millisecond, ms below a second, else s."""
    if seconds < 1e-3:
        return f"{seconds * 1e6:.1f} us"
    return f"{seconds * 1e3:.1f} ms" if seconds < 1 else f"{seconds:.2f} s"


def _rate(per_second: float) -> str:
    """Calls per second, with as many decimals as a slow case (an end-to-end trial: well under one) needs."""
    return f"{per_second:.0f}" if per_second >= 10 else f"{per_second:.3g}"


def summarize(path: Path) -> str:
    data = json.loads(Path(path).read_text())
    by_name = {b["name"]: b for b in data["benchmarks"]}
    median = {name: b["stats"]["median"] for name, b in by_name.items()}
    machine = data["machine_info"]
    lines = [
        f"# Benchmarks {path.stem}",
        "",
        f"CPU: {machine.get('cpu', {}).get('brand_raw', machine.get('processor', '?'))}; "
        f"{machine.get('cpu', {}).get('count', '?')} cores; "
        "1 torch thread; OMP/MKL threads 1 (Makefile). Medians.",
        "",
        "| benchmark | median | per second |",
        "|---|---|---|",
    ]
    for name, b in by_name.items():
        lines.append(f"| {name} | {_duration(b['stats']['median'])} | {_rate(1 / b['stats']['median'])} |")
    peak_name = "test_matmul_peak"
    lines += ["", "## Ratios and rates measured in this run", ""]
    if peak_name in by_name:
        peak = by_name[peak_name]["extra_info"]["flops"] / median[peak_name] / 1e9
        lines.append(f"- fp32 matmul peak (512^3, 1 thread): {peak:.1f} GFLOP/s")
        for name, b in by_name.items():
            flops = b["extra_info"].get("flops")
            if flops and name != peak_name:
                rate = flops / median[name] / 1e9
                lines.append(
                    f"- {name}: {flops / 1e6:.1f} MFLOP per step, {rate:.1f} GFLOP/s = {rate / peak:.0%} of the matmul peak"
                )
    pairs = [
        (
            "6-agent critic, stacked vs loop (speed-up)",
            "test_six_agent_critic_stacked_vs_loop[loop]",
            "test_six_agent_critic_stacked_vs_loop[stacked]",
        ),
        ("CD-MADDPG update / MADDPG update (cost ratio)", "test_learner_update[cd_maddpg]", "test_learner_update[maddpg]"),
    ]
    for title, a, b in pairs:
        if a in median and b in median:
            lines.append(f"- {title}: {median[a] / median[b]:.2f}")
    if "test_per_sample_256" in median and "test_per_update_256" in median:
        lines.append(
            "- PER sample 256 + update 256 at capacity 2^20: "
            f"{(median['test_per_sample_256'] + median['test_per_update_256']) * 1e3:.3f} ms"
        )
    lines += _end_to_end(by_name, median, peak if peak_name in by_name else None)
    lines += _targets(median)
    return "\n".join(lines) + "\n"


def _end_to_end(by_name: dict, median: dict, peak: float | None) -> list[str]:
    """Steps per second of the short real trials, their time shares and the achieved FLOP rate of their updates."""
    rows = [(name.split("[")[1].rstrip("]"), b) for name, b in by_name.items() if name.startswith("test_end_to_end_trial[")]
    if not rows:
        return []
    lines = [
        "",
        "## End to end: a 100-episode quick trial (one process, 1 torch thread)",
        "",
        "| learner | env steps | updates | steps/s | update share | env share | other | update GFLOP/s | of peak |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for algo, b in rows:
        info = b["extra_info"]
        flops = by_name.get(f"test_learner_update[{algo}]", {}).get("extra_info", {}).get("flops")
        rate = flops * info["updates"] / info["update_time_s"] / 1e9 if flops and info["update_time_s"] > 0 else float("nan")
        of_peak = f"{rate / peak:.0%}" if peak else "?"
        other = 1 - info["update_share"] - info["env_share"]
        lines.append(
            f"| {algo} | {info['env_steps']} | {info['updates']} | {info['env_steps'] / b['stats']['median']:.0f} | "
            f"{info['update_share']:.2f} | {info['env_share']:.2f} | {other:.2f} | {rate:.1f} | {of_peak} |"
        )
    one, two = median.get("test_two_trials_with_jobs[1]"), median.get("test_two_trials_with_jobs[2]")
    if one and two:
        lines.append(
            f"\nTwo MADDPG trials: {one:.1f} s with --jobs 1, {two:.1f} s with --jobs 2: throughput ratio {one / two:.2f}."
        )
    return lines


# The speed targets: (description, value from the medians, target, True when the value must be at least the target).
TARGETS = [
    ("kinematic env steps/s", lambda m: 1 / m["test_env_step[kinematic]"], 40_000, True),
    (
        "PER sample + update of 256 at 2^20 (ms)",
        lambda m: (m["test_per_sample_256"] + m["test_per_update_256"]) * 1e3,
        0.3,
        False,
    ),
    (
        "stacked 6-agent critic vs loop (speed-up)",
        lambda m: m["test_six_agent_critic_stacked_vs_loop[loop]"] / m["test_six_agent_critic_stacked_vs_loop[stacked]"],
        2.0,
        True,
    ),
    (
        "CD-MADDPG / MADDPG update cost",
        lambda m: m["test_learner_update[cd_maddpg]"] / m["test_learner_update[maddpg]"],
        1.3,
        False,
    ),
    (
        "--jobs 2 / --jobs 1 throughput",
        lambda m: m["test_two_trials_with_jobs[1]"] / m["test_two_trials_with_jobs[2]"],
        1.8,
        True,
    ),
]


def _targets(median: dict) -> list[str]:
    lines = ["", "## Targets", "", "| target | measured | wanted | met |", "|---|---|---|---|"]
    for what, value, target, at_least in TARGETS:
        try:
            measured = value(median)
        except KeyError:
            continue
        met = measured >= target if at_least else measured <= target
        lines.append(f"| {what} | {measured:.3g} | {'>=' if at_least else '<='} {target:g} | {'yes' if met else 'no'} |")
    return lines


if __name__ == "__main__":
    print(summarize(Path(sys.argv[1])), end="")
