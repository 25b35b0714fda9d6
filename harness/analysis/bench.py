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
    lines += _stacking(by_name, median, peak if peak_name in by_name else None)
    lines += update_paths(by_name)
    lines += _targets(by_name, median)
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


STACKED_STEP, STACKED_TRIAL = "test_stacked_gradient_step", "test_stacked_trial"
LEARNERS = ("ddpg", "ddpg_single", "maddpg", "cd_maddpg")


def stacked_throughput_ratio(by_name: dict, median: dict, algo: str, k: int) -> float:
    """Env steps per second of a group of K seeds over that of one seed alone (same run): what stacking buys."""
    one, many = by_name[f"{STACKED_TRIAL}[{algo}-1]"], by_name[f"{STACKED_TRIAL}[{algo}-{k}]"]
    rate = lambda b: b["extra_info"]["env_steps"] / b["stats"]["median"]  # noqa: E731
    return rate(many) / rate(one)


def _stacking(by_name: dict, median: dict, peak: float | None) -> list[str]:
    """Per algorithm and K: the group's env-step throughput over one seed's, and the stacked gradient step's FLOP rate."""
    ks = sorted({b["extra_info"]["stack"] for n, b in by_name.items() if n.startswith(STACKED_TRIAL + "[")})
    if not ks:
        return []
    lines = [
        "",
        "## Seed stacking: K seeds of one algorithm in one process (paper schedule, 1 torch thread)",
        "",
        "Throughput: env steps per second of all K seeds of a 30-episode group, updates and evaluation included, over",
        "that of one seed (K = 1) in the same run. Update rate: FLOPs of one stacked gradient step over its median time.",
        "",
        "| learner | " + " | ".join(f"K = {k}: throughput, update GFLOP/s (of peak)" for k in ks) + " |",
        "|---|" + "---|" * len(ks),
    ]
    for algo in LEARNERS:
        cells = []
        for k in ks:
            try:
                ratio = f"{stacked_throughput_ratio(by_name, median, algo, k):.2f}x"
            except KeyError:
                ratio = "?"
            step = by_name.get(f"{STACKED_STEP}[{algo}-{k}]")
            if step:
                rate = step["extra_info"]["flops"] / step["stats"]["median"] / 1e9
                cells.append(f"{ratio}, {rate:.1f}" + (f" ({rate / peak:.0%})" if peak else ""))
            else:
                cells.append(ratio)
        lines.append(f"| {algo} | " + " | ".join(cells) + " |")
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
    ("kinematic env step in a batch of 5 (us per env)", lambda m: m["test_env_step_in_a_batch_of_5"] / 5 * 1e6, 40, False),
]


def _step_time(median: dict, algo: str, k: int) -> float:
    """The median time of one stacked gradient step of K seeds."""
    return median[f"{STACKED_STEP}[{algo}-{k}]"]


def _share_of_peak(by_name: dict, median: dict, algo: str, k: int) -> float:
    """A stacked gradient step's FLOP rate over the matmul peak of the same run."""
    peak = by_name["test_matmul_peak"]["extra_info"]["flops"] / median["test_matmul_peak"]
    return by_name[f"{STACKED_STEP}[{algo}-{k}]"]["extra_info"]["flops"] / _step_time(median, algo, k) / peak


def _update_cause(by_name: dict, median: dict, algo: str) -> str:
    """Why stacking buys what it buys: what a gradient step of 3 seeds costs against one seed's (3 = nothing in the
    step is shared), and the share of the group's time its updates take."""
    cost = _step_time(median, algo, 3) / _step_time(median, algo, 1)
    share = by_name[f"{STACKED_TRIAL}[{algo}-3]"]["extra_info"].get("update_share")
    text = f"a 3-seed update costs {cost:.2f}x a 1-seed one (3x: nothing shared)"
    return text + (f"; updates take {share:.0%} of the group's time" if share else "")


def _peak_cause(by_name: dict, median: dict, algo: str) -> str:
    """Why the share of peak stays low: a 3-seed step against three 1-seed steps, and the 1-seed step's own share."""
    over_three = _step_time(median, algo, 3) / (3 * _step_time(median, algo, 1))
    return (
        f"a 3-seed step costs {over_three:.2f}x three 1-seed steps; "
        f"one seed's step reaches {_share_of_peak(by_name, median, algo, 1):.0%} of the peak"
    )


def _env_cause(by_name: dict, median: dict) -> str:
    """How much of a kinematic step is PyBullet's and how much the task's own numpy and Python."""
    calls, step = median["test_env_step_simulator_calls"], median["test_env_step[kinematic]"]
    return f"its PyBullet calls alone take {calls * 1e6:.1f} us of the {step * 1e6:.1f} us step"


# Seed stacking (issue 13), from the whole benchmark entries: (description, value, target, at least, cause).
STACKING_TARGETS = [
    *(
        (
            f"{algo}: throughput of K = 3 over K = 1",
            lambda b, m, a=algo: stacked_throughput_ratio(b, m, a, 3),
            target,
            True,
            lambda b, m, a=algo: _update_cause(b, m, a),
        )
        for algo, target in (("ddpg", 2.0), ("ddpg_single", 3.0), ("maddpg", 2.0), ("cd_maddpg", 2.0))
    ),
    *(
        (
            f"{algo}: stacked update at K = 3, share of the matmul peak",
            lambda b, m, a=algo: _share_of_peak(b, m, a, 3),
            0.5,
            True,
            lambda b, m, a=algo: _peak_cause(b, m, a),
        )
        for algo in LEARNERS
    ),
]
# The env targets' cause: the simulator's share of a step (test_env_step_simulator_calls).
ENV_TARGETS = ("kinematic env steps/s", "kinematic env step in a batch of 5 (us per env)")


def _targets(by_name: dict, median: dict) -> list[str]:
    """The targets table: each target's value measured in this run, whether it is met, and for a miss its measured
    cause from the same run (where the bench measures one)."""
    lines = [
        "",
        "## Targets",
        "",
        "| target | measured | wanted | met | measured cause of a miss (same run) |",
        "|---|---|---|---|---|",
    ]
    targets = [(w, lambda b, m, v=v: v(m), t, a, _env_cause if w in ENV_TARGETS else None) for w, v, t, a in TARGETS]
    for what, value, target, at_least, cause in targets + STACKING_TARGETS:
        try:
            measured = value(by_name, median)
        except KeyError:
            continue
        met = measured >= target if at_least else measured <= target
        why = ""
        if not met and cause is not None:
            try:
                why = cause(by_name, median)
            except KeyError:  # a run without the benchmark the cause is measured by
                pass
        sign = ">=" if at_least else "<="
        lines.append(f"| {what} | {measured:.3g} | {sign} {target:g} | {'yes' if met else 'no'} | {why} |")
    return lines


UPDATE_STEP, UPDATE_SEGMENT = "test_update_path_step", "test_update_path_segment"
STEP_FLOOR, SEGMENT_FLOOR = 1.5, 1.3
"""The speed issue's floors for compiled over reference: the update at K = 3, a measured `paper`-settings segment."""


def _by_params(by_name: dict, prefix: str) -> dict[tuple, dict]:
    """The benchmarks of one test keyed by their (algo, K, update) from ``extra_info``."""
    return {
        (b["extra_info"]["algo"], b["extra_info"]["stack"], b["extra_info"]["update"]): b
        for name, b in by_name.items()
        if name.startswith(prefix + "[")
    }


def segment_speedups(by_name: dict) -> dict[str, float]:
    """Per learner: a group of 3 seeds' env-step throughput on the compiled path over the reference path's (the
    segment benchmark), where the run has both."""
    segments = _by_params(by_name, UPDATE_SEGMENT)
    rate = lambda b: b["extra_info"]["env_steps"] / b["stats"]["median"]  # noqa: E731
    out = {}
    for algo in LEARNERS:
        pair = [segments.get((algo, 3, path)) for path in ("reference", "compiled")]
        if None not in pair:
            out[algo] = rate(pair[1]) / rate(pair[0])
    return out


def update_paths(by_name: dict) -> list[str]:
    """Compiled over reference, per learner: the gradient step's speed-up at K = 1 and 3, and a group of 3 seeds'
    env-step throughput at the paper schedule, each a ratio of medians measured in this run, against the floors."""
    steps, segments = _by_params(by_name, UPDATE_STEP), _by_params(by_name, UPDATE_SEGMENT)
    if not steps and not segments:
        return []
    lines = [
        "",
        "## Update paths: compiled over reference (same run, 1 torch thread)",
        "",
        f"Step: one gradient step of each of K seeds (compiled warmed up), reference median over compiled median; floor "
        f"{STEP_FLOOR}x at K = 3. Segment: env steps per second of a group of 3 seeds, 30 episodes at the `paper` "
        f"schedule, everything included (compiled warmed up first), compiled over reference; floor {SEGMENT_FLOOR}x.",
        "",
        "| learner | step, K = 1 | step, K = 3 | segment, K = 3 |",
        "|---|---|---|---|",
    ]
    for algo in LEARNERS:
        cells = []
        for k in (1, 3):
            pair = [steps.get((algo, k, path)) for path in ("reference", "compiled")]
            cells.append("?" if None in pair else f"{pair[0]['stats']['median'] / pair[1]['stats']['median']:.2f}x")
        speedup = segment_speedups(by_name).get(algo)
        cells.append("?" if speedup is None else f"{speedup:.2f}x")
        lines.append(f"| {algo} | " + " | ".join(cells) + " |")
    return lines


PREVIOUS = "-previous-code.json"
"""A run of the previous code's stacked gradient step (``test_stacked_gradient_step``, commit 4c3f823, before the pure
step), saved beside the update-path runs under this suffix: what the reference path's per-seed step costs against
the batched one it replaced."""


def update_paths_section(bench_dir: Path) -> str:
    """paper_repro.md's update-path benchmark: the newest run's ratios (:func:`update_paths`) and, where a run of the
    previous code is beside it, each path's step at K = 1 and 3 against the previous code's."""
    runs = sorted(p for p in bench_dir.glob("*.json") if not p.name.endswith(PREVIOUS) and not p.name.endswith("-steps.json"))
    if not runs:
        raise FileNotFoundError(f"no update-path benchmark under {bench_dir}; run make bench")
    data = json.loads(runs[-1].read_text())
    by_name = {b["name"]: b for b in data["benchmarks"]}
    cpu = data["machine_info"].get("cpu", {}).get("brand_raw", "?")
    lines = [f"From `results/bench/update_paths/{runs[-1].name}` ({cpu}, 1 torch thread):", "", *update_paths(by_name)[3:]]
    steps, previous = runs[-1].with_name(runs[-1].stem + "-steps.json"), runs[-1].with_name(runs[-1].stem + PREVIOUS)
    if steps.exists() and previous.exists():
        new = {b["name"]: b["stats"]["median"] for b in json.loads(steps.read_text())["benchmarks"]}
        old = {b["name"]: b["stats"]["median"] for b in json.loads(previous.read_text())["benchmarks"]}
        lines += [
            "",
            f"Against the previous code (its batched stacked step, `{previous.name}`, and `{steps.name}`, two runs "
            "one after the other on the same machine): the median step of each path, ms, and its ratio to the "
            "previous code's (above 1: faster).",
            "",
            "| learner | K | previous | reference | compiled | reference / previous | compiled / previous |",
            "|---|---|---|---|---|---|---|",
        ]
        for algo in LEARNERS:
            for k in (1, 3):
                o, r, c = (
                    old[f"{STACKED_STEP}[{algo}-{k}]"],
                    new[f"{UPDATE_STEP}[{algo}-{k}-reference]"],
                    new[f"{UPDATE_STEP}[{algo}-{k}-compiled]"],
                )
                lines.append(f"| {algo} | {k} | {1e3 * o:.1f} | {1e3 * r:.1f} | {1e3 * c:.1f} | {o / r:.2f}x | {o / c:.2f}x |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(summarize(Path(sys.argv[1])), end="")
