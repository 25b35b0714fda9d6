"""Command line over both wings:
``python -m harness {run, tune, heldout, ablate, paper-tuned, calibrate, replay, tolerance, scenes, guard, verify,
migrate, aggregate, figures, sensitivity, report, check, compare, export, watch, tuning, list}``.

Running (builds envs and learners): run, tune, heldout, ablate, paper-tuned, calibrate, replay, tolerance, scenes, guard.
Analysing (reads files only, needs neither torch nor pybullet): aggregate, figures, sensitivity, report, check, compare,
export, watch, tuning.

    python -m harness run --profile quick --algos all --seeds 0-4 --jobs 2
    python -m harness run --profile smoke --set train.episodes=20 --dry-run
    python -m harness aggregate --profile quick
    python -m harness tolerance --profile quick
    python -m harness figures --profile quick ; python -m harness scenes
    python -m harness check --profile smoke
    python -m harness compare build/mine   # fresh trials beside the committed ones
    python -m harness report --profile quick
    python -m harness replay results/runs/paper/ddpg_single/seed_0 --out ddpg_single.gif
    python -m harness export --profile paper ; python -m harness watch --profile paper --every 30
    python -m harness tune --algos ddpg_single,maddpg
    python -m harness list
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from . import tuned_ablations
from .cast import ABLATIONS, DESCRIPTIONS, ENTRANTS, PAPER_ALGORITHMS, PEER_ENTRY_POINTS, PEERS
from .config import available_profiles, check_name
from .store import RESULTS_DIR, RUNS_DIR, TABLES_DIR

ARM_NAMES = tuple(arm.name for arm in tuned_ablations.ARMS)

FIGURES_DIR = Path(__file__).resolve().parents[1] / "figures"
BUILD_DIR = Path(__file__).resolve().parents[1] / "build"


def parse_seeds(text: str) -> list[int]:
    """'0-4' -> [0..4]; '0,3,7' -> [0, 3, 7]; ranges and lists combine: '0-2,9'."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            if "-" in part:
                low, high = (int(v) for v in part.split("-", 1))
                if high < low:
                    raise ValueError
                seeds.extend(range(low, high + 1))
            else:
                seeds.append(int(part))
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds must look like 0-4 or 0,3,7 (non-negative), got {text!r}") from None
    if any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"seeds must be distinct and non-negative, got {text!r}")
    return seeds


def parse_algos(text: str) -> list[str]:
    """Comma list of registered ids, the references scripted_ik, random, and the peers sb3_ddpg, sb3_td3 (built from
    their entry points); 'all' is the paper's four, 'ablations' the ablations, 'peers' the peers."""
    groups = {"all": list(PAPER_ALGORITHMS), "ablations": list(ABLATIONS), "peers": list(PEERS)}
    algos: list[str] = []
    for token in text.split(","):
        for algo in groups.get(token, [token]):
            if algo in PEER_ENTRY_POINTS:
                algos.append(_outside_learner(PEER_ENTRY_POINTS[algo], peer=True))
                continue
            if ":" in algo:  # an outside learner, package.module:factory
                algos.append(_outside_learner(algo))
                continue
            if algo not in ENTRANTS:
                known = ", ".join(["all", "ablations", *ENTRANTS])
                raise argparse.ArgumentTypeError(f"unknown algorithm {algo!r}; known: {known}")
            if algo not in algos:
                algos.append(algo)
    return algos


def _outside_learner(entry_point: str, peer: bool = False) -> str:
    """An outside learner's entry point, once it imports and its name (the factory's) can name a store folder that no
    registered entrant uses (``peer``: one of the cast's peers, named there)."""
    from .run.agents import entrant_id, load_factory

    try:
        load_factory(entry_point)
        name = check_name(entrant_id(entry_point))
    except ValueError as error:
        hint = " (the peers need the optional extra: pip install -e .[peers])" if peer else ""
        raise argparse.ArgumentTypeError(f"{error}{hint}") from None
    if name in ENTRANTS and not peer:
        raise argparse.ArgumentTypeError(f"{entry_point!r}: its name {name!r} is a registered entrant's; rename the factory")
    return entry_point


def _profile_name(text: str) -> str:
    try:
        return check_name(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _profile_name_or_file(text: str) -> str:
    return text if text.endswith(".toml") else _profile_name(text)


def _profile_arg(parser: argparse.ArgumentParser, files: bool = False) -> None:
    """``--profile``: a name from configs/ (``files``: or a TOML file given by its path)."""
    kind = _profile_name_or_file if files else _profile_name
    where = " or a path to a .toml file" if files else ""
    parser.add_argument("--profile", type=kind, default="quick", help=f"one of: {', '.join(available_profiles())}{where}")


def _outputs(args: argparse.Namespace) -> None:
    """Where a command writes, when not told: beside the committed results for the default store, else inside the
    given ``--root`` (``<root>/tables``, ``<root>/figures``): nothing is written outside ``--root`` or ``--out``."""
    default = args.root == RUNS_DIR
    args.tables = TABLES_DIR if default else args.root / "tables"
    if args.out is None:
        figures = args.command in ("figures", "animations")
        args.out = (FIGURES_DIR if default else args.root / "figures") if figures else args.tables


def _root_arg(parser: argparse.ArgumentParser) -> None:
    """``--root``: the results store a command reads or writes."""
    parser.add_argument("--root", type=Path, default=RUNS_DIR, help="results store root")


class _DefaultsFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Appends an option's default to its help, unless it has none (None) or the help already says what it is."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        return text if action.default is None or "default" in text else super()._get_help_string(action)


class _CommandParser(argparse.ArgumentParser):
    """A subcommand's parser: ``--help`` shows every option's default."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", _DefaultsFormatter)
        super().__init__(*args, **kwargs)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m harness", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_CommandParser)

    run = commands.add_parser("run", help="run (or resume) a sweep of seeded trials")
    _profile_arg(run, files=True)
    run.add_argument(
        "--algos",
        type=parse_algos,
        default=list(PAPER_ALGORITHMS),
        help="all | ablations | comma list of ids and outside learners' package.module:factory",
    )
    run.add_argument("--seeds", type=parse_seeds, default=None, help="e.g. 0-4 or 0,3,7 (default: the profile's seeds)")
    run.add_argument("--jobs", type=int, default=2, help="parallel trial processes (local backend)")
    run.add_argument(
        "--stack",
        type=int,
        default=1,
        help="seeds of one algorithm trained together in one process (results as alone, bit for bit; see README)",
    )
    run.add_argument("--backend", choices=["loky", "dask"], default="loky")
    run.add_argument("--scheduler", default=None, help="Dask scheduler address for --backend dask")
    run.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE", help="override a profile value"
    )
    run.add_argument(
        "--name",
        type=_profile_name,
        default=None,
        help="store the trials under this name instead of the profile's (default with --set: <profile>-<config hash>)",
    )
    _root_arg(run)
    run.add_argument("--dry-run", action="store_true", help="print the plan and the resolved config, run nothing")
    run.add_argument("--no-progress", action="store_true", help="no progress bar (one line per finished trial still)")

    for name, help_text in (
        ("aggregate", "write results/tables/<profile>_*.csv and .md"),
        ("figures", "write figures/*.png and .pdf"),
    ):
        sub = commands.add_parser(name, help=help_text)
        _profile_arg(sub)
        _root_arg(sub)
        sub.add_argument(
            "--out", type=Path, default=None, help="default: results/tables or figures/, or <root>/tables or <root>/figures"
        )
        sub.add_argument(
            "--beside",
            type=Path,
            default=None,
            help="another store whose trials of the profile join these (e.g. results/runs: your learner beside the "
            "committed built-ins, nothing copied); the two must have run the same configuration",
        )
        if name == "figures":
            sub.add_argument(
                "--x", dest="x_axis", choices=["episode", "env_steps"], default="episode", help="x axis of figures 5-9"
            )
    scenes = commands.add_parser("scenes", help="render the scene figures 3-4 (figures/fig3_scene_front, fig4_scene_top)")
    scenes.add_argument("--out", type=Path, default=FIGURES_DIR)

    tolerance = commands.add_parser(
        "tolerance", help="roll out the final policies: results/tables/<profile>_tolerance.csv (success vs thresholds)"
    )
    _profile_arg(tolerance)
    _root_arg(tolerance)
    tolerance.add_argument("--out", type=Path, default=None, help="default: results/tables, or <root>/tables")
    _learner_arg(tolerance)

    sensitivity = commands.add_parser(
        "sensitivity", help="results/tables/sensitivity.csv and .md: the headline under the quick profile's variants"
    )
    _root_arg(sensitivity)
    sensitivity.add_argument("--out", type=Path, default=None, help="default: results/tables, or <root>/tables")

    report = commands.add_parser("report", help="rewrite the generated sections of README.md and paper_repro.md from the tables")
    _profile_arg(report)
    report.add_argument("--tables", type=Path, default=TABLES_DIR, help="where the tables are")
    report.add_argument("--root", type=Path, default=RUNS_DIR, help="where the trials are (default: results/runs)")
    report.add_argument(
        "--out", type=Path, default=None, help="write the filled README.md and paper_repro.md here (required with other --tables)"
    )

    check = commands.add_parser("check", help="fail when a final success rate falls below the committed baseline")
    _profile_arg(check)
    _root_arg(check)
    check.add_argument("--baseline", type=Path, default=None, help="default: results/baselines/<profile>.json")
    check.add_argument("--write-baseline", action="store_true", help="regenerate the baseline from the current results")

    guard = commands.add_parser(
        "guard", help="retrain the first episodes of guarded committed trials and compare (see harness.run.guard)"
    )
    guard.add_argument(
        "--write",
        action="store_true",
        help="record this CPU's retrained prefixes in results/reference/reproduction_guard.parquet",
    )

    calibrate = commands.add_parser(
        "calibrate",
        help="train this project's DDPG-Single and SB3's DDPG on panda-gym's PandaReachDense-v3 in one common setting "
        "(the missing trials; pip install -e .[calibration]), then the calibration table and figure",
    )
    calibrate.add_argument("--seeds", type=parse_seeds, default=None, help="default: the calibration's five, 0-4")
    calibrate.add_argument("--root", type=Path, default=None, help="the calibration's store (default: results/calibration)")

    compare = commands.add_parser(
        "compare",
        help="fresh trials beside the committed ones of the same profile, algorithm and seed: equal bit for bit or where "
        "they first differ (same CPU kind), else against the committed seeds' spread",
    )
    compare.add_argument("fresh", type=Path, help="the store of the fresh trials (a --root you trained into)")
    compare.add_argument("--against", type=Path, default=RUNS_DIR, help="the committed store")

    verify = commands.add_parser("verify", help="check a profile's trials against their manifests and the profile's own config")
    _profile_arg(verify, files=True)
    _root_arg(verify)
    verify.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE")
    verify.add_argument("--name", type=_profile_name, default=None, help="the name the trials are stored under (as for run)")

    migrate = commands.add_parser(
        "migrate", help="write manifest.json for complete trials that have none (one-off, store format 1)"
    )
    _root_arg(migrate)

    replay = commands.add_parser(
        "replay", help="render a stored policy's episodes on its profile's first evaluation targets (GIF or MP4)"
    )
    replay.add_argument("run_dir", type=Path, help="a complete trial's folder, e.g. results/runs/paper/ddpg_single/seed_0")
    replay.add_argument("--targets", type=int, default=3, help="how many of the profile's evaluation targets, in order")
    replay.add_argument(
        "--out",
        type=Path,
        default=None,
        help=".gif or .mp4 (default: build/replays/<profile>_<algo>_<seed>.gif)",
    )
    replay.add_argument("--fps", type=int, default=10, help="frames per second (one frame per env step)")
    replay.add_argument("--camera", choices=["front", "top"], default="front")
    _learner_arg(replay)

    animations = commands.add_parser(
        "animations", help="figures/animations/<profile>_<algo>.gif: each learner's median seed on the first targets"
    )
    _profile_arg(animations)
    _root_arg(animations)
    animations.add_argument("--out", type=Path, default=None, help="default: figures/, or <root>/figures")
    _learner_arg(animations)

    export = commands.add_parser(
        "export", help="one long table per kind of row, per-seed finals and rliable score arrays of a profile"
    )
    _profile_arg(export)
    _root_arg(export)
    export.add_argument("--out", type=Path, default=None, help="default: build/export/<profile>")

    watch = commands.add_parser("watch", help="the trials of a profile in progress: episodes, recent success and distance, ETA")
    _profile_arg(watch, files=True)
    _root_arg(watch)
    watch.add_argument("--every", type=float, default=0.0, help="refresh every this many seconds until Ctrl-C (0: once)")

    tune = commands.add_parser(
        "tune", help="run or resume the pre-registered tuning study (harness/protocol.py) of one or more learners"
    )
    tune.add_argument("--algos", type=_tuned_algos, required=True, help="comma-separated, of: " + ", ".join(PAPER_ALGORITHMS))
    tune.add_argument("--trials", type=int, default=None, help="stop at this many finished trials (default: the protocol's)")
    tune.add_argument("--root", type=Path, default=None, help="study files (default: results/tuning)")
    tune.add_argument("--runs", type=Path, default=None, help="the trials' training folders (default: build/tuning)")
    tune.add_argument("--no-progress", action="store_true", help="no progress bar (logs stay short)")

    heldout = commands.add_parser(
        "heldout", help="the tuning study's held-out check: today's and the selected config of each learner on the test seeds"
    )
    heldout.add_argument("--algos", type=_tuned_algos, required=True, help="comma-separated, of: " + ", ".join(PAPER_ALGORITHMS))
    heldout.add_argument("--which", choices=["today", "selected", "both"], default="both")
    heldout.add_argument(
        "--seeds", type=parse_seeds, default=None, help="of 2000-2009 (default: the committed test seeds, 2000-2004)"
    )
    heldout.add_argument("--peers", action="store_true", help="with ddpg_single's selected config: SB3 DDPG and TD3 on 3 seeds")
    heldout.add_argument("--jobs", type=int, default=2)
    heldout.add_argument("--stack", type=int, default=5, help="seeds per process (the peers always train alone)")
    heldout.add_argument("--no-progress", action="store_true")
    _root_arg(heldout)

    ablate = commands.add_parser(
        "ablate", help="the ablation arms at the tuning budget (harness/tuned_ablations.py), on the held-out seeds"
    )
    ablate.add_argument("--arms", type=_arms, required=True, help="all, or comma-separated of: " + ", ".join(ARM_NAMES))
    _preregistered_run_args(ablate, "of 2000-2009 (default: all ten)", stack=5)

    tuned = commands.add_parser(
        "paper-tuned",
        help="the paper_tuned runs (harness/paper_tuned.py): each learner's selected configuration at the paper's budget",
    )
    tuned.add_argument("--algos", type=_tuned_algos, required=True, help="comma-separated, of: " + ", ".join(PAPER_ALGORITHMS))
    _preregistered_run_args(tuned, "of 0-9, e.g. 0-3 (default: all ten)", stack=10)

    tuning = commands.add_parser(
        "tuning",
        help="the tuning study as data: results/tables/tuning_*.csv, figures/tuning_search and its doc section; once all "
        "its trials are in, the paper_tuned reading (results/tables/paper_tuned_*, figures/paper_tuned_*)",
    )
    tuning.add_argument("--root", type=Path, default=None, help="study files (default: results/tuning)")
    tuning.add_argument(
        "--tables", type=Path, default=None, help="where the tables go (default: results/tables, or <root>/tables)"
    )
    tuning.add_argument("--out", type=Path, default=None, help="where the figure goes (default: figures/, or <root>/figures)")

    listing = commands.add_parser("list", help="profiles, algorithms and complete trials")
    _root_arg(listing)
    return parser


def _preregistered_run_args(parser: argparse.ArgumentParser, seeds: str, stack: int) -> None:
    """The options of a command that trains pre-registered runs: which seeds, how many processes and seeds each."""
    parser.add_argument("--seeds", type=parse_seeds, default=None, help=seeds)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--stack", type=int, default=stack, help="seeds per process")
    parser.add_argument("--no-progress", action="store_true")
    _root_arg(parser)


def _learner_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--learner",
        dest="trusted",
        action="append",
        default=[],
        metavar="PACKAGE.MODULE:FACTORY",
        help="an outside learner whose stored trials may be rolled out: its code is imported only when named here",
    )


def _arms(text: str) -> list[str]:
    arms = list(ARM_NAMES) if text == "all" else [a.strip() for a in text.split(",") if a.strip()]
    unknown = [a for a in arms if a not in ARM_NAMES]
    if unknown or not arms:
        raise argparse.ArgumentTypeError(
            f"the pre-registered arms are {', '.join(ARM_NAMES)}; not {', '.join(unknown) or text!r}"
        )
    return arms


def _tuned_algos(text: str) -> list[str]:
    algos = [a.strip() for a in text.split(",") if a.strip()]
    unknown = [a for a in algos if a not in PAPER_ALGORITHMS]
    if unknown or not algos:
        raise argparse.ArgumentTypeError(
            f"the tuning study covers {', '.join(PAPER_ALGORITHMS)}; not {', '.join(unknown) or text!r}"
        )
    return algos


def _tune(args: argparse.Namespace) -> int:
    """Runs each named study to its trial count, one trial at a time; a kill loses at most a checkpoint interval."""
    from tqdm import tqdm

    from . import protocol
    from .config import load_run_config
    from .run import tune

    trials = protocol.TRIALS if args.trials is None else args.trials
    if trials < 1:
        print("--trials must be >= 1", file=sys.stderr)
        return 2
    train = load_run_config(protocol.PROFILE).train
    episodes = train.episodes * len(train.seed_range)  # a trial's training episodes, all its seeds together
    for algo in args.algos:
        with tqdm(total=episodes, desc=f"tune {algo}", disable=args.no_progress, unit="ep") as bar:

            def say(line: str) -> None:  # a trial finished: its line, and the bar starts again for the next
                tqdm.write(line)
                bar.reset()

            tune.run_study(algo, trials, args.root or tune.TUNING_ROOT, args.runs or tune.RUNS_ROOT, say, lambda: bar.update(1))
    return 0


def _heldout(args: argparse.Namespace) -> int:
    """Trains the held-out check's runs (pre-registered in paper_repro.md): for each learner today's config and, once
    its study is complete, the selected one, on the test seeds; with ``--peers``, SB3 DDPG and TD3 beside the
    selected DDPG-Single."""
    from . import protocol
    from .config import load_run_config
    from .run.sweep import plan, run_sweep
    from .run.tune import heldout_config

    seeds = list(protocol.TEST_SEEDS) if args.seeds is None else args.seeds
    if not _seeds_within(seeds, tuned_ablations.SEEDS):
        return 2
    runs = []
    for algo in args.algos:
        try:
            if args.which in ("today", "both"):
                runs.append((load_run_config(protocol.TEST_PROFILE), [algo], seeds, args.stack))
            if args.which in ("selected", "both"):
                runs.append((heldout_config(algo), [algo], seeds, args.stack))
            if args.peers and algo == "ddpg_single":
                peers = parse_algos("peers")
                runs.append((heldout_config(algo), peers, list(protocol.TEST_SEEDS[:3]) if args.seeds is None else seeds, 1))
        except (ValueError, argparse.ArgumentTypeError) as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
    ok = True
    for config, algos, seeds, stack in runs:
        print(f"{config.profile}: {', '.join(algos)} seeds {seeds[0]}-{seeds[-1]}", flush=True)
        try:
            report = run_sweep(
                config, plan(config, algos, seeds, args.root), args.jobs, show_progress=not args.no_progress, stack=stack
            )
        except KeyboardInterrupt as stop:
            return _sweep_stopped(stop)
        ok = ok and report.ok
    return 0 if ok else 1


def _seeds_within(seeds: list[int], allowed: tuple[int, ...]) -> bool:
    """Whether every seed is a pre-registered one; else one line on stderr."""
    outside = sorted(set(seeds) - set(allowed))
    if outside:
        print(f"error: --seeds must be of {allowed[0]}-{allowed[-1]}, not {', '.join(map(str, outside))}", file=sys.stderr)
    return not outside


def _ablate(args: argparse.Namespace) -> int:
    """Trains the pre-registered ablation arms (harness/tuned_ablations.py), each stored as ``ablation-<arm>``."""
    from .run.sweep import plan, run_sweep
    from .run.tune import arm_config

    seeds = list(tuned_ablations.SEEDS) if args.seeds is None else args.seeds
    if not _seeds_within(seeds, tuned_ablations.SEEDS):
        return 2
    ok = True
    for arm in (a for a in tuned_ablations.ARMS if a.name in args.arms):
        try:
            config = arm_config(arm)
        except ValueError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        print(f"{config.profile}: {arm.algo} seeds {', '.join(map(str, seeds))}", flush=True)
        try:
            report = run_sweep(config, plan(config, [arm.algo], seeds, args.root), args.jobs, not args.no_progress, args.stack)
        except KeyboardInterrupt as stop:
            return _sweep_stopped(stop)
        print(report.summary(), flush=True)
        ok = ok and report.ok
    return 0 if ok else 1


def _sweep_stopped(stop: KeyboardInterrupt) -> int:
    """A sweep stopped by Ctrl-C or SIGTERM: one line on what is kept, and the shell's status for the signal."""
    signum = getattr(stop, "signum", signal.SIGINT)
    print(
        f"\n{signal.Signals(signum).name}: sweep stopped; finished trials are kept, and rerunning the same command "
        "resumes the others from their last checkpoints",
        file=sys.stderr,
    )
    return 128 + signum


def _paper_tuned(args: argparse.Namespace) -> int:
    """Trains `paper_tuned`'s runs (pre-registered in harness/paper_tuned.py): per learner its selected configuration
    on `paper`'s budget, seeds and evaluation targets, stored as ``paper_tuned-<algo>-<trial>``."""
    from . import paper_tuned
    from .run.sweep import plan, run_sweep
    from .run.tune import heldout_config

    seeds = list(paper_tuned.SEEDS) if args.seeds is None else args.seeds
    if not _seeds_within(seeds, paper_tuned.SEEDS):
        return 2
    if args.jobs < 1 or args.stack < 1:
        print("error: --jobs and --stack must be >= 1", file=sys.stderr)
        return 2
    ok = True
    for algo in args.algos:
        try:
            config = heldout_config(algo, profile=paper_tuned.BASE_PROFILE, prefix=paper_tuned.NAME)
        except ValueError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        print(f"{config.profile}: {algo} seeds {', '.join(map(str, seeds))}", flush=True)
        trials = plan(config, [algo], seeds, args.root)
        try:
            report = run_sweep(config, trials, args.jobs, show_progress=not args.no_progress, stack=args.stack)
        except KeyboardInterrupt as stop:
            return _sweep_stopped(stop)
        print(report.summary(), flush=True)
        ok = ok and report.ok
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    """Runs one command; a damaged or inconsistent store, or a path the file system refuses (an --out that is a file,
    a full disk), is one line on stderr and exit status 2, not a traceback."""
    from .store import StoreError

    try:
        return _main(argv)
    except (StoreError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    if args.command in ("aggregate", "figures", "tolerance", "sensitivity", "animations"):
        _outputs(args)
    if args.command == "list":
        from algorithms import ALGORITHMS

        from .store import completed_trials

        print("profiles:", ", ".join(available_profiles()))
        for entrant in ENTRANTS.values():
            description = ALGORITHMS[entrant.id].description if entrant.id in ALGORITHMS else DESCRIPTIONS[entrant.id]
            print(f"  {entrant.id:20s} {entrant.label:22s} {description}")
        for profile in available_profiles():
            trials = completed_trials(args.root, profile)
            print(f"{profile}: {len(trials)} complete trial(s)")
        return 0

    if args.command == "run":
        if args.jobs < 1 or args.stack < 1:
            print("--jobs and --stack must be >= 1", file=sys.stderr)
            return 2
        from .config import load_run_config, named_run
        from .run.sweep import plan, run_sweep
        from .store import check_same_config

        try:
            config = named_run(load_run_config(args.profile, args.overrides), args.overrides, args.name)
        except ValueError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        check_same_config(args.root, config.profile, config.to_dict())
        seeds = args.seeds if args.seeds is not None else config.train.seed_range
        trials = plan(config, args.algos, seeds, args.root)
        if config.profile != Path(args.profile).stem:
            print(f"stored as {config.profile!r}: {args.root / config.profile}", file=sys.stderr)
        if args.dry_run:
            import json

            print(json.dumps(config.to_dict(), indent=2))
            for t in trials:
                print(f"{t.algo} seed {t.seed} -> {t.run_dir}")
            return 0
        try:
            report = run_sweep(
                config, trials, args.jobs, args.backend, args.scheduler, show_progress=not args.no_progress, stack=args.stack
            )
        except ValueError as error:  # a backend that cannot start: no scheduler given, or none answering
            print(f"error: {error}", file=sys.stderr)
            return 2
        except KeyboardInterrupt as stop:
            return _sweep_stopped(stop)
        print(report.summary())
        counts = {s: list(report.statuses.values()).count(s) for s in ("complete", "skipped", "busy", "diverged", "failed")}
        print(
            f"{len(trials)} trial(s): {counts['complete']} run, {counts['skipped']} already complete, "
            f"{counts['busy']} being trained by another process, {counts['diverged']} diverged (written as they stood), "
            f"{counts['failed']} failed"
        )
        if counts["skipped"] and Path(args.root).resolve() == RUNS_DIR.resolve():
            print(
                f"the {counts['skipped']} already complete are the committed trials in {RUNS_DIR / config.profile}, reused as "
                "they are; to retrain from scratch into a store of your own: --root DIR (make reproduce ROOT=DIR)"
            )
        return 0 if report.ok else 1

    if args.command == "tune":
        return _tune(args)

    if args.command == "heldout":
        return _heldout(args)

    if args.command == "paper-tuned":
        return _paper_tuned(args)

    if args.command == "ablate":
        return _ablate(args)

    if args.command == "tuning":
        from .analysis.report import update_documents
        from .analysis.tuning import write_tuning
        from .study import TUNING_ROOT

        root = args.root or TUNING_ROOT
        own = args.root is not None and Path(args.root).resolve() != TUNING_ROOT.resolve()  # a study of one's own
        tables = args.tables or (root / "tables" if own else TABLES_DIR)
        figures = args.out or (root / "figures" if own else FIGURES_DIR)
        tables.mkdir(parents=True, exist_ok=True)
        for path in write_tuning(root, tables, figures):
            print(path)
        if not own:  # the pre-registered readings of the committed store, each once all its trials are in
            from .analysis import ablation_reading, tuned_reading

            for path in [
                *tuned_reading.write_reading(RUNS_DIR, tables, figures),
                *ablation_reading.write_reading(RUNS_DIR, tables),
            ]:
                print(path)
        if tables.resolve() == TABLES_DIR.resolve() and not own:  # the committed tables: refresh the committed docs
            for path in update_documents(TABLES_DIR, "paper"):
                print(f"updated {path}")
        return 0

    if args.command in ("aggregate", "figures"):
        from .analysis.figures import draw_figures
        from .analysis.results import Results
        from .analysis.tables import write_result_tables

        results = Results.open(args.root, args.profile)
        if args.beside is not None:
            if args.beside.resolve() == Path(args.root).resolve() or args.out.resolve() in (
                TABLES_DIR.resolve(),
                FIGURES_DIR.resolve(),
            ):
                print("error: --beside needs a --root of your own (its tables and figures go there)", file=sys.stderr)
                return 2
            try:
                results = results.beside(Results.open(args.beside, args.profile))
            except ValueError as error:
                print(f"error: {error}", file=sys.stderr)
                return 2
        if args.command == "aggregate":
            paths = write_result_tables(results, args.out)
        else:
            paths = draw_figures(results, args.out, args.tables, args.x_axis)
        for path in paths:
            print(path)
        return 0

    if args.command == "scenes":
        from .run.scenes import write_scene_figures

        for path in write_scene_figures(args.out):
            print(path)
        return 0

    if args.command == "tolerance":
        from .run.tolerance import write_tolerance_table

        print(write_tolerance_table(args.root, args.profile, args.out, tuple(args.trusted)))
        return 0

    if args.command == "sensitivity":
        from .analysis.studies import write_sensitivity

        for path in write_sensitivity(args.root, args.out):
            print(path)
        return 0

    if args.command == "report":
        import shutil

        from .analysis.report import DOCUMENTS, update_documents

        documents = DOCUMENTS
        if args.out is not None:
            args.out.mkdir(parents=True, exist_ok=True)
            documents = tuple(Path(shutil.copy(doc, args.out / doc.name)) for doc in DOCUMENTS)
        elif args.tables.resolve() != TABLES_DIR.resolve():
            print(
                "error: report --tables DIR would fill the committed README.md and paper_repro.md with other tables' "
                "numbers; add --out DIR for filled copies",
                file=sys.stderr,
            )
            return 2
        shared = args.tables.resolve() == TABLES_DIR.resolve()  # the other profiles' sections need the committed tables
        for path in update_documents(args.tables, args.profile, documents, shared, args.root):
            print(f"updated {path}")
        return 0

    if args.command == "calibrate":
        from . import calibration as plan
        from .analysis.calibration import write_calibration

        try:
            from .run.calibrate import run_trial
        except ImportError as missing:
            print(f"error: the calibration needs panda-gym: pip install -e .[calibration] ({missing})", file=sys.stderr)
            return 2
        root = args.root or RESULTS_DIR / plan.ROOT
        own = args.root is not None
        for side in plan.SIDES:
            for seed in args.seeds if args.seeds is not None else plan.SEEDS:
                print(f"{side} seed {seed}: {run_trial(side, seed, root)}", flush=True)
        tables, figures = (root / "tables", root / "figures") if own else (TABLES_DIR, FIGURES_DIR)
        for path in write_calibration(root, tables, figures):
            print(path)
        return 0

    if args.command == "compare":
        from .analysis.compare import compare_markdown, compare_stores

        if not args.fresh.is_dir():
            print(f"error: {args.fresh} is not a directory: give the --root you trained into", file=sys.stderr)
            return 2
        table = compare_stores(args.fresh, args.against)
        if table.empty:
            print(f"error: no finished trials under {args.fresh}", file=sys.stderr)
            return 2
        print(compare_markdown(table), end="")
        return 1 if (table["verdict"] == "differs").any() else 0

    if args.command == "verify":
        from .config import load_run_config, named_run
        from .store import completed_trials, config_hash, read_json

        if not args.profile.endswith(".toml") and args.profile not in available_profiles():  # a run stored under a name
            trials = completed_trials(args.root, args.profile)  # every manifest and file verified on the way
            if not trials:
                print(f"error: no profile and no trials named {args.profile!r} under {args.root}", file=sys.stderr)
                return 2
            print(f"{len(trials)} complete trial(s) of {args.profile!r} verified against their manifests (no profile file)")
            return 0
        config = named_run(load_run_config(args.profile, args.overrides), args.overrides, args.name)
        expected = config_hash(config.to_dict())
        trials = completed_trials(args.root, config.profile)  # every manifest and file verified on the way
        if not trials:
            print(f"error: no complete trials of {config.profile!r} under {args.root}: nothing to verify", file=sys.stderr)
            return 2
        stale = [
            f"{algo} seed {seed}"
            for algo, seed, folder in trials
            if read_json(folder / "manifest.json")["config_hash"] != expected
        ]
        print(f"{len(trials)} complete trial(s) of {config.profile!r} verified against their manifests")
        if stale:
            print(
                f"error: {len(stale)} trial(s) ran with another config than the profile's now: {', '.join(stale)}",
                file=sys.stderr,
            )
            return 1
        return 0

    if args.command == "replay":
        from .run.replay import write_replay
        from .store import check_place, verify_trial

        if not (args.run_dir / "meta.json").exists():
            print(f"error: {args.run_dir} holds no trial (no meta.json)", file=sys.stderr)
            return 2
        if args.fps < 1:
            print("error: --fps must be >= 1", file=sys.stderr)
            return 2
        place = check_place(args.run_dir, verify_trial(args.run_dir)["manifest"])  # the default name: the folder's own
        out = args.out or BUILD_DIR / "replays" / f"{place['profile']}_{place['algo']}_{place['seed']}.gif"
        if out.exists() and not out.is_file():
            print(f"error: --out {out} exists and is not a file", file=sys.stderr)
            return 2
        try:
            rows = write_replay(args.run_dir, out, args.targets, args.fps, camera=args.camera, trusted=tuple(args.trusted))
        except ValueError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        for i, row in enumerate(rows):
            print(
                f"target {i}: {'success' if row['success'] else 'no success'}, final distance "
                f"{100 * row['final_horizontal_distance_m']:.1f} cm, angle {row['final_angle_deg']:.1f} deg"
            )
        print(out)
        return 0

    if args.command == "animations":
        from .run.replay import write_animations

        for path in write_animations(args.root, args.profile, args.out, args.tables, tuple(args.trusted)):
            print(path)
        return 0

    if args.command == "export":
        from .analysis.export import export_profile

        paths, left_out = export_profile(args.root, args.profile, args.out or BUILD_DIR / "export" / args.profile)
        for line in [*map(str, paths), *left_out]:
            print(line)
        return 0

    if args.command == "watch":
        import time

        from .analysis.live import running_trials

        profile = Path(args.profile).stem
        if not (args.root / profile).is_dir() and profile not in available_profiles():
            print(f"error: no profile and no trials named {profile!r} under {args.root}", file=sys.stderr)
            return 2
        while True:
            table = running_trials(args.root, profile)
            print(f"{profile}: {len(table)} trial(s) in progress under {args.root / profile}")
            if len(table):
                print(table.to_string(index=False, float_format=lambda v: f"{v:.3g}", na_rep="-"))
            if args.every <= 0:
                return 0
            time.sleep(args.every)

    if args.command == "migrate":
        from .store import migrate

        written = migrate(args.root)
        print(f"wrote {len(written)} manifest(s) under {args.root}")
        return 0

    if args.command == "guard":
        from .run.guard import GUARDED, expected_prefix, retrain_prefix, write_reference

        if args.write:
            print(f"wrote {write_reference()}")
            return 0
        failed = 0
        for profile, algo, seed in GUARDED:
            expected = expected_prefix(profile, algo, seed)
            if expected is None:
                print(f"{profile} {algo} seed {seed}: no reference for this CPU (run with --write)")
                failed += 1
                continue
            retrained = retrain_prefix(RUNS_DIR / profile / algo / f"seed_{seed}")
            columns = [c for c in expected[0].columns if c != "wall_time_s"]
            same = retrained[columns].equals(expected[0][columns])
            failed += not same
            print(f"{profile} {algo} seed {seed}: {'equal to' if same else 'DIFFERS from'} {expected[1]}")
        return 1 if failed else 0

    if args.command == "check":
        from .analysis.check import run_check

        baseline = args.baseline or RESULTS_DIR / "baselines" / f"{args.profile}.json"
        return run_check(args.root, args.profile, baseline, write=args.write_baseline)
    return 2


if __name__ == "__main__":
    sys.exit(main())
