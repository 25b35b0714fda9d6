"""The running wing's commands (they build envs and learners): one ``<command>_options(parser)`` and one
``<command>(args) -> exit status`` each. A handler parses nothing and computes nothing itself: it checks what the
parser cannot, calls the module that does the work, and prints what came of it."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from .. import tuned_ablations
from ..cast import PAPER_ALGORITHMS
from ..store import RESULTS_DIR, RUNS_DIR, TABLES_DIR
from .options import (
    ARM_NAMES,
    BUILD_DIR,
    FIGURES_DIR,
    arms,
    fail,
    learner_arg,
    out_arg,
    outputs,
    parse_algos,
    parse_seeds,
    plan_args,
    preregistered_run_args,
    profile_arg,
    profile_name,
    root_arg,
    seeds_within,
    sweep_stopped,
    tuned_algos,
)

TUNED = "comma-separated, of: " + ", ".join(PAPER_ALGORITHMS)


def run_options(parser: argparse.ArgumentParser) -> None:
    profile_arg(parser, files=True)
    parser.add_argument(
        "--algos",
        type=parse_algos,
        default=list(PAPER_ALGORITHMS),
        help="all | ablations | comma list of ids and outside learners' package.module:factory",
    )
    parser.add_argument("--seeds", type=parse_seeds, default=None, help="e.g. 0-4 or 0,3,7 (default: the profile's seeds)")
    parser.add_argument("--jobs", type=int, default=2, help="parallel trial processes (local backend)")
    parser.add_argument(
        "--stack",
        type=int,
        default=1,
        help="seeds of one algorithm trained together in one process (results as alone, bit for bit; see README)",
    )
    parser.add_argument("--backend", choices=["loky", "dask"], default="loky")
    parser.add_argument("--scheduler", default=None, help="Dask scheduler address for --backend dask")
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE", help="override a profile value"
    )
    parser.add_argument(
        "--name",
        type=profile_name,
        default=None,
        help="store the trials under this name instead of the profile's (default with --set: <profile>-<config hash>)",
    )
    root_arg(parser)
    plan_args(parser, dry_run=False)
    parser.add_argument(
        "--dry-run", action="store_true", help="print the plan, its cost estimate and the resolved config, train nothing"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar (one line per finished trial still)")


def run(args: argparse.Namespace) -> int:
    """Runs or resumes a sweep; with ``--dry-run`` prints its plan and resolved config only."""
    if args.jobs < 1 or args.stack < 1:
        return fail("--jobs and --stack must be >= 1")
    from ..config import load_run_config, named_run
    from ..run.sweep import plan, run_sweep
    from ..store import check_same_config

    try:
        config = named_run(load_run_config(args.profile, args.overrides), args.overrides, args.name)
    except ValueError as error:
        return fail(str(error))
    check_same_config(args.root, config.profile, config.to_dict())
    seeds = args.seeds if args.seeds is not None else config.train.seed_range
    trials = plan(config, args.algos, seeds, args.root)
    if config.profile != Path(args.profile).stem:
        print(f"stored as {config.profile!r}: {args.root / config.profile}", file=sys.stderr)
    if args.dry_run:
        print(json.dumps(config.to_dict(), indent=2))
        for t in trials:
            print(f"{t.algo} seed {t.seed} -> {t.run_dir}")
    stop = _plan_stops([(config, trials)], args.jobs, args.stack, args.yes, args.dry_run)
    if stop is not None:
        return stop
    try:
        report = run_sweep(
            config, trials, args.jobs, args.backend, args.scheduler, show_progress=not args.no_progress, stack=args.stack
        )
    except ValueError as error:  # a backend that cannot start: no scheduler given, or none answering
        return fail(str(error))
    except KeyboardInterrupt as stop:
        return sweep_stopped(stop)
    print(report.summary())
    print(report.counts())
    if report.count("skipped") and Path(args.root).resolve() == RUNS_DIR.resolve():
        print(
            f"the {report.count('skipped')} already complete are the committed trials in {RUNS_DIR / config.profile}, "
            "reused as they are; to retrain from scratch into a store of your own: --root DIR (make reproduce ROOT=DIR)"
        )
    return 0 if report.ok else 1


CONFIRM_EXIT = 3
"""The exit status of a command that stopped before training to ask (:func:`harness.costs.needs_confirmation`)."""


def _plan_stops(runs: list, jobs: int, stack: int, yes: bool, dry_run: bool) -> int | None:
    """Prints the plan of ``runs`` (``(config, trials)`` pairs) with its cost estimate from the committed costs, and
    returns the exit status to stop with: 0 for a dry run, :data:`CONFIRM_EXIT` for a plan over the budget that asks
    first without ``--yes``; None to go on and train."""
    from ..costs import NOTHING, estimate, plan_lines
    from ..run.agents import entrant_id
    from ..store import is_complete

    total = NOTHING
    for config, trials in runs:
        left = [entrant_id(t.algo) for t in trials if not is_complete(t.run_dir)]
        part = estimate(config.to_dict(), left, jobs, stack, RUNS_DIR)
        print("\n".join(plan_lines(config.profile, part)), flush=True)
        total = total + part
    if len(runs) > 1:
        print(f"all: {total.trials} trial(s), {total.core_hours:.1f} core-hours, {total.wall_hours:.1f} h wall", flush=True)
    return _stop_before_training(total, yes, dry_run)


def _stop_before_training(plan, yes: bool, dry_run: bool) -> int | None:
    """The exit status to stop with once a plan is printed: 0 for a dry run, :data:`CONFIRM_EXIT` (with the line
    that says how to go on) for a plan over the budget without ``--yes``; None to go on and train."""
    from ..costs import needs_confirmation

    if dry_run:
        return 0
    stop = needs_confirmation(plan, yes)
    if stop is not None:
        print(stop, file=sys.stderr)
        return CONFIRM_EXIT
    return None


def tune_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--algos", type=tuned_algos, required=True, help=TUNED)
    parser.add_argument("--trials", type=int, default=None, help="stop at this many finished trials (default: the protocol's)")
    parser.add_argument("--root", type=Path, default=None, help="study files (default: results/tuning)")
    parser.add_argument("--runs", type=Path, default=None, help="the trials' training folders (default: build/tuning)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar (logs stay short)")
    plan_args(parser)


def tune(args: argparse.Namespace) -> int:
    """Runs each named study to its trial count, one trial at a time; a kill loses at most a checkpoint interval."""
    from tqdm import tqdm

    from .. import protocol
    from ..config import load_run_config
    from ..costs import plan_lines, tuning_estimate
    from ..run import tune

    trials = protocol.TRIALS if args.trials is None else args.trials
    if trials < 1:
        return fail("--trials must be >= 1")
    root = args.root or tune.TUNING_ROOT
    plan = tuning_estimate(
        TABLES_DIR / "tuning_trials.csv", {a: max(0, trials - tune.finished_trials(a, root)) for a in args.algos}
    )
    print("\n".join(plan_lines(f"tuning {', '.join(args.algos)}", plan)), flush=True)
    stop = _stop_before_training(plan, args.yes, args.dry_run)
    if stop is not None:
        return stop
    train = load_run_config(protocol.PROFILE).train
    episodes = train.episodes * len(train.seed_range)  # a trial's training episodes, all its seeds together
    for algo in args.algos:
        with tqdm(total=episodes, desc=f"tune {algo}", disable=args.no_progress, unit="ep") as bar:

            def say(line: str) -> None:  # a trial finished: its line, and the bar starts again for the next
                tqdm.write(line)
                bar.reset()

            tune.run_study(algo, trials, root, args.runs or tune.RUNS_ROOT, say, lambda: bar.update(1))
    return 0


def heldout_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--algos", type=tuned_algos, required=True, help=TUNED)
    parser.add_argument("--which", choices=["today", "selected", "both"], default="both")
    parser.add_argument(
        "--seeds", type=parse_seeds, default=None, help="of 2000-2009 (default: the committed test seeds, 2000-2004)"
    )
    parser.add_argument(
        "--peers",
        action="store_true",
        help="with ddpg_single's selected config: SB3 DDPG and TD3 beside it (on --seeds; default: the first 3 test seeds)",
    )
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--stack", type=int, default=5, help="seeds per process (the peers always train alone)")
    parser.add_argument(
        "--update",
        choices=["reference", "compiled"],
        default="reference",
        help="the selected configurations' update path; compiled: stored as <run>-compiled, beside the reference run",
    )
    parser.add_argument("--no-progress", action="store_true")
    plan_args(parser)
    root_arg(parser)


def heldout(args: argparse.Namespace) -> int:
    """Trains the held-out check's runs (pre-registered in paper_repro.md): for each learner today's config and, once
    its study is complete, the selected one, on the test seeds; with ``--peers``, SB3 DDPG and TD3 beside the
    selected DDPG-Single."""
    from .. import protocol
    from ..config import load_run_config
    from ..run.compiled import compiled_variant
    from ..run.tune import heldout_config

    seeds = list(protocol.TEST_SEEDS) if args.seeds is None else args.seeds
    if not seeds_within(seeds, tuned_ablations.SEEDS):
        return 2
    runs = []
    for algo in args.algos:
        try:
            if args.which in ("today", "both"):
                runs.append((load_run_config(protocol.TEST_PROFILE), [algo], seeds, args.stack))
            if args.which in ("selected", "both"):
                config = heldout_config(algo)
                runs.append((compiled_variant(config) if args.update == "compiled" else config, [algo], seeds, args.stack))
            if args.peers and algo == "ddpg_single":
                peers = parse_algos("peers")
                runs.append((heldout_config(algo), peers, list(protocol.TEST_SEEDS[:3]) if args.seeds is None else seeds, 1))
        except (ValueError, argparse.ArgumentTypeError) as error:
            return fail(str(error))
    return _train_runs(runs, args)


def ablate_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--arms", type=arms, required=True, help="all, or comma-separated of: " + ", ".join(ARM_NAMES))
    preregistered_run_args(parser, "of 2000-2009 (default: all ten)", stack=5)


def ablate(args: argparse.Namespace) -> int:
    """Trains the pre-registered ablation arms (harness/tuned_ablations.py), each stored as ``ablation-<arm>``."""
    from ..run.tune import arm_config

    seeds = list(tuned_ablations.SEEDS) if args.seeds is None else args.seeds
    if not seeds_within(seeds, tuned_ablations.SEEDS):
        return 2
    try:
        runs = [(arm_config(arm), [arm.algo], seeds, args.stack) for arm in tuned_ablations.ARMS if arm.name in args.arms]
    except ValueError as error:
        return fail(str(error))
    return _train_runs(runs, args)


def paper_tuned_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--algos", type=tuned_algos, required=True, help=TUNED)
    preregistered_run_args(parser, "of 0-9, e.g. 0-3 (default: all ten)", stack=10)


def paper_tuned(args: argparse.Namespace) -> int:
    """Trains `paper_tuned`'s runs (pre-registered in harness/paper_tuned.py): per learner its selected configuration
    on `paper`'s budget, seeds and evaluation targets, stored as ``paper_tuned-<algo>-<trial>``."""
    from .. import paper_tuned
    from ..run.tune import heldout_config

    seeds = list(paper_tuned.SEEDS) if args.seeds is None else args.seeds
    if not seeds_within(seeds, paper_tuned.SEEDS):
        return 2
    try:
        runs = [
            (heldout_config(algo, profile=paper_tuned.BASE_PROFILE, prefix=paper_tuned.NAME), [algo], seeds, args.stack)
            for algo in args.algos
        ]
    except ValueError as error:
        return fail(str(error))
    return _train_runs(runs, args)


def _train_runs(runs: list, args: argparse.Namespace) -> int:
    """Trains each pre-registered run ``(config, algos, seeds, stack)`` in turn into the store ``args.root``, after
    printing the plan and its estimate (and stopping there for ``--dry-run``, or over the budget without ``--yes``):
    one line before each run, its sweep's summary after; exit status 1 when a trial failed, the signal's status when
    stopped."""
    from ..run.sweep import plan, run_sweep

    if args.jobs < 1 or any(stack < 1 for *_, stack in runs):
        return fail("--jobs and --stack must be >= 1")
    planned = [(config, algos, seeds, stack, plan(config, algos, seeds, args.root)) for config, algos, seeds, stack in runs]
    stacks = {stack for *_, stack, _ in planned}
    stop = _plan_stops([(c, t) for c, *_, t in planned], args.jobs, max(stacks, default=1), args.yes, args.dry_run)
    if stop is not None:
        return stop
    ok = True
    for config, algos, seeds, stack, trials in planned:
        print(f"{config.profile}: {', '.join(algos)} seeds {', '.join(map(str, seeds))}", flush=True)
        try:
            report = run_sweep(config, trials, args.jobs, show_progress=not args.no_progress, stack=stack)
        except KeyboardInterrupt as stop:
            return sweep_stopped(stop)
        print(report.summary(), flush=True)
        ok = ok and report.ok
    return 0 if ok else 1


def calibrate_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", type=parse_seeds, default=None, help="default: the calibration's five, 0-4")
    parser.add_argument("--root", type=Path, default=None, help="the calibration's store (default: results/calibration)")


def calibrate(args: argparse.Namespace) -> int:
    """Trains the calibration's missing trials on panda-gym (harness/calibration.py), then its table and figure."""
    from .. import calibration as plan
    from ..analysis.calibration import write_calibration

    try:
        from ..run.calibrate import run_trial
    except ImportError as missing:
        return fail(f"the calibration needs panda-gym: pip install -e .[calibration] ({missing})")
    root = args.root or RESULTS_DIR / plan.ROOT
    for side in plan.SIDES:
        for seed in args.seeds if args.seeds is not None else plan.SEEDS:
            print(f"{side} seed {seed}: {run_trial(side, seed, root)}", flush=True)
    tables, figures = (root / "tables", root / "figures") if args.root is not None else (TABLES_DIR, FIGURES_DIR)
    for path in write_calibration(root, tables, figures):
        print(path)
    return 0


def replay_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", type=Path, help="a complete trial's folder, e.g. results/runs/paper/ddpg_single/seed_0")
    parser.add_argument("--targets", type=int, default=3, help="how many of the profile's evaluation targets, in order")
    parser.add_argument(
        "--out", type=Path, default=None, help=".gif or .mp4 (default: build/replays/<profile>_<algo>_<seed>.gif)"
    )
    parser.add_argument("--fps", type=int, default=10, help="frames per second (one frame per env step)")
    parser.add_argument("--camera", choices=["front", "top"], default="front")
    learner_arg(parser)


def replay(args: argparse.Namespace) -> int:
    """Renders a stored policy's episodes on its profile's first evaluation targets and says how each ended."""
    from ..run.replay import write_replay
    from ..store import check_place, verify_trial

    if not (args.run_dir / "meta.json").exists():
        return fail(f"{args.run_dir} holds no trial (no meta.json)")
    if args.fps < 1:
        return fail("--fps must be >= 1")
    place = check_place(args.run_dir, verify_trial(args.run_dir)["manifest"])  # the default name: the folder's own
    out = args.out or BUILD_DIR / "replays" / f"{place['profile']}_{place['algo']}_{place['seed']}.gif"
    if out.exists() and not out.is_file():
        return fail(f"--out {out} exists and is not a file")
    try:
        rows = write_replay(args.run_dir, out, args.targets, args.fps, camera=args.camera, trusted=tuple(args.trusted))
    except ValueError as error:
        return fail(str(error))
    for i, row in enumerate(rows):
        print(
            f"target {i}: {'success' if row['success'] else 'no success'}, final distance "
            f"{100 * row['final_horizontal_distance_m']:.1f} cm, angle {row['final_angle_deg']:.1f} deg"
        )
    print(out)
    return 0


def _policies_options(parser: argparse.ArgumentParser, where: str) -> None:
    """The options of a command that rolls out a profile's stored policies: which, from where, written where."""
    profile_arg(parser)
    root_arg(parser)
    out_arg(parser, where)
    learner_arg(parser)


def animations_options(parser: argparse.ArgumentParser) -> None:
    _policies_options(parser, "figures/, or <root>/figures")


def animations(args: argparse.Namespace) -> int:
    from ..run.replay import write_animations

    tables, out = outputs(args, figures=True)
    for path in write_animations(args.root, args.profile, out, tables, tuple(args.trusted)):
        print(path)
    return 0


def tolerance_options(parser: argparse.ArgumentParser) -> None:
    _policies_options(parser, "results/tables, or <root>/tables")


def tolerance(args: argparse.Namespace) -> int:
    from ..run.tolerance import write_tolerance_table

    print(write_tolerance_table(args.root, args.profile, outputs(args)[1], tuple(args.trusted)))
    return 0


def scenes_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=FIGURES_DIR)


def scenes(args: argparse.Namespace) -> int:
    from ..run.scenes import write_scene_figures

    for path in write_scene_figures(args.out):
        print(path)
    return 0


def guard_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--write",
        action="store_true",
        help="record this CPU's retrained prefixes in results/reference/reproduction_guard.parquet",
    )


def guard(args: argparse.Namespace) -> int:
    """Retrains each guarded trial's first episodes and says whether they equal what this CPU kind must give."""
    from ..run.guard import check_guarded, write_reference

    if args.write:
        print(f"wrote {write_reference()}")
        return 0
    verdicts = check_guarded()
    for line, _ in verdicts:
        print(line)
    return 0 if all(same for _, same in verdicts) else 1


def env_report_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=RESULTS_DIR / "reference" / "env_report.json")
    parser.add_argument("--episodes", type=int, default=1000, help="seeded targets per kinematic evaluation")
    parser.add_argument("--dynamic-episodes", type=int, default=200, help="seeded targets for the dynamic mode")


def env_report(args: argparse.Namespace) -> int:
    """The task's reference numbers (reachable region, the scripted controller's success), measured into ``--out``."""
    from ..run.env_report import write_env_report

    try:
        report = write_env_report(args.out, args.episodes, args.dynamic_episodes)
    except ValueError as error:
        return fail(str(error))
    print(json.dumps({k: v for k, v in report.items() if k != "config"}, indent=2))
    return 0


def enter_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("entrant", help="a learner of the cast (ddpg, ddpg_single, maddpg, cd_maddpg) or package.module:factory")
    parser.add_argument("--space", type=Path, required=True, help="its search space (TOML; spaces/<id>.toml for the cast)")
    parser.add_argument(
        "--stage",
        choices=["search", "reading", "all"],
        default="all",
        help="the search to its selection, the reading seeds, or both",
    )
    parser.add_argument("--seeds", type=parse_seeds, default=None, help="reading seeds, of 4000-4009 (default: all ten)")
    parser.add_argument("--jobs", type=int, default=1, help="processes for the reading seeds")
    parser.add_argument("--stack", type=int, default=2, help="reading seeds per process")
    parser.add_argument("--backend", choices=["loky", "dask"], default="loky", help="for the reading seeds, as run has it")
    parser.add_argument("--scheduler", default=None, help="the Dask scheduler's address (with --backend dask)")
    parser.add_argument("--no-progress", action="store_true")
    plan_args(parser)


def enter(args: argparse.Namespace) -> int:
    """Puts one entrant through the paper-budget protocol (harness/paper_budget.py): its search at the reading budget
    to a selection, then its reading seeds; resumable after a kill at any point. The leaderboard is ``read
    paper_budget``'s once every entrant is in."""
    from .. import paper_budget as plan
    from ..costs import (
        NOTHING,
        Estimate,
        committed_references,
        per_trial_core_s,
        plan_lines,
        search_trial_equivalents,
    )
    from ..cpukind import cpu_kind
    from ..run import enter as runner
    from ..run.sweep import plan as sweep_plan
    from ..run.sweep import run_sweep
    from ..space import load_space

    try:
        entrant = runner.Entrant(args.entrant, load_space(args.space))
        seeds = list(plan.READING_SEEDS) if args.seeds is None else args.seeds
        if not seeds_within(seeds, plan.READING_SEEDS):
            return 2
        base = entrant.base(entrant.search_profile)
    except ValueError as error:
        return fail(str(error))
    if args.jobs < 1 or args.stack < 1:
        return fail("--jobs and --stack must be >= 1")
    chosen = runner.selection(entrant)
    refs, kind = committed_references(RUNS_DIR), cpu_kind()
    found = per_trial_core_s(base.to_dict(), entrant.id, refs, kind)
    done = runner.episodes_done(entrant)
    search_left = 0.0 if chosen is not None else search_trial_equivalents(entrant.trials, done)
    reading_left = [s for s in seeds if chosen is None or not runner.reading_done(entrant, chosen, s)]
    estimate = NOTHING
    parts = {
        "search": search_left if args.stage != "reading" else 0.0,
        "reading": len(reading_left) if args.stage != "search" else 0,
    }
    for seeds_left in (n for n in parts.values() if n):
        hours = (found[0] * seeds_left / 3600) if found else 0.0
        basis = (found[1],) if found and not estimate.basis else ()  # one basis line: both parts cost the same per seed
        unknown = () if found else (entrant.id,)
        estimate = estimate + Estimate(math.ceil(seeds_left), round(seeds_left * plan.EPISODES), hours, hours, basis, unknown)
    print(
        f"{entrant.id}: {len(entrant.space)} knobs, {entrant.trials} trials, "
        f"rungs {', '.join(f'{r:,}' for r in entrant.rungs)} episodes"
        + (f"; selected: trial {chosen}" if chosen is not None else "")
    )
    print("\n".join(plan_lines(f"enter {entrant.id} ({args.stage}; in 20,000-episode seeds, at most)", estimate)), flush=True)
    stop = _stop_before_training(estimate, args.yes, args.dry_run)
    if stop is not None:
        return stop
    if args.stage != "reading":
        chosen = runner.search(entrant, say=lambda line: print(line, flush=True))
        print(f"{entrant.id}: selected trial {chosen}", flush=True)
    if args.stage == "search":
        return 0
    if chosen is None:
        return fail(f"{entrant.id}: no selection yet: run enter {args.entrant} --space {args.space} --stage search first")
    config = runner.reading_config(entrant, chosen)
    trials = sweep_plan(config, [entrant.learner], seeds, RUNS_DIR)
    try:
        report = run_sweep(config, trials, args.jobs, args.backend, args.scheduler, not args.no_progress, args.stack)
    except KeyboardInterrupt as stopped:
        return sweep_stopped(stopped)
    except ValueError as error:
        return fail(str(error))
    print(report.summary(), flush=True)
    return 0 if report.ok else 1
