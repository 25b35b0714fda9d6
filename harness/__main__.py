"""Command line over both wings: ``python -m harness COMMAND``, one handler per command (:data:`COMMANDS`).

Running (builds envs and learners; :mod:`harness.cli.running`):
  run          run (or resume) a sweep of seeded trials
  tune         run or resume the pre-registered tuning study (harness/protocol.py)
  heldout      the tuning study's held-out check on the test seeds
  ablate       the pre-registered ablation arms (harness/tuned_ablations.py)
  paper-tuned  each learner's selected configuration at the paper's budget (harness/paper_tuned.py)
  enter        one entrant through the paper-budget protocol (harness/paper_budget.py): search, selection, reading
  calibrate    this project's DDPG-Single and SB3's DDPG on panda-gym (harness/calibration.py)
  replay       render a stored policy's episodes (GIF or MP4)
  animations   each learner's median seed, rendered (figures/animations/)
  tolerance    roll out the final policies: success against the thresholds
  scenes       render the scene figures 3-4
  env-report   the task's reference numbers: reachable region, the scripted controller's success
  guard        the reproduction guard: retrain the start of committed trials, compare
Analysing (reads files only, needs neither torch nor pybullet; :mod:`harness.cli.analysing`):
  aggregate    a profile's result tables      figures      its figures 5-9
  sensitivity  the headline under variants    report       the generated sections of README.md and paper_repro.md
  check        success against the baseline   compare      fresh trials beside the committed ones
  export       long tables and score arrays   watch        trials in progress
  tuning       the tuning study's tables and figure   read  one pre-registered reading's tables (read --list)
The store: verify (trials against manifests and config), migrate (manifests for old trials), list.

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
import sys
from collections.abc import Callable
from typing import NamedTuple

from .cli import analysing, running
from .cli.options import CommandParser


class Command(NamedTuple):
    """One command: its one-line help, what adds its options to its parser, and what runs it (returns the exit status)."""

    help: str
    options: Callable[[argparse.ArgumentParser], None]
    handler: Callable[[argparse.Namespace], int]


COMMANDS: dict[str, Command] = {
    "run": Command("run (or resume) a sweep of seeded trials", running.run_options, running.run),
    "aggregate": Command("write results/tables/<profile>_*.csv and .md", analysing.aggregate_options, analysing.aggregate),
    "figures": Command("write figures/*.png and .pdf", analysing.figures_options, analysing.figures),
    "scenes": Command(
        "render the scene figures 3-4 (figures/fig3_scene_front, fig4_scene_top)", running.scenes_options, running.scenes
    ),
    "env-report": Command(
        "the task's reference numbers (results/reference/env_report.json): reachable region, scripted IK's success",
        running.env_report_options,
        running.env_report,
    ),
    "tolerance": Command(
        "roll out the final policies: results/tables/<profile>_tolerance.csv (success vs thresholds)",
        running.tolerance_options,
        running.tolerance,
    ),
    "sensitivity": Command(
        "results/tables/sensitivity.csv and .md: the headline under the quick profile's variants",
        analysing.sensitivity_options,
        analysing.sensitivity,
    ),
    "report": Command(
        "rewrite the generated sections of README.md and paper_repro.md from the tables",
        analysing.report_options,
        analysing.report,
    ),
    "check": Command(
        "fail when a final success rate falls below the committed baseline", analysing.check_options, analysing.check
    ),
    "guard": Command(
        "retrain the first episodes of guarded committed trials and compare (see harness.run.guard)",
        running.guard_options,
        running.guard,
    ),
    "calibrate": Command(
        "train this project's DDPG-Single and SB3's DDPG on panda-gym's PandaReachDense-v3 in one common setting "
        "(the missing trials; pip install -e .[calibration]), then the calibration table and figure",
        running.calibrate_options,
        running.calibrate,
    ),
    "compare": Command(
        "fresh trials beside the committed ones of the same profile, algorithm and seed: equal bit for bit or where "
        "they first differ (same CPU kind), else against the committed seeds' spread",
        analysing.compare_options,
        analysing.compare,
    ),
    "verify": Command(
        "check a profile's trials against their manifests and the profile's own config",
        analysing.verify_options,
        analysing.verify,
    ),
    "migrate": Command(
        "write manifest.json for complete trials that have none (one-off, store format 1)",
        analysing.migrate_options,
        analysing.migrate,
    ),
    "replay": Command(
        "render a stored policy's episodes on its profile's first evaluation targets (GIF or MP4)",
        running.replay_options,
        running.replay,
    ),
    "animations": Command(
        "figures/animations/<profile>_<algo>.gif: each learner's median seed on the first targets",
        running.animations_options,
        running.animations,
    ),
    "export": Command(
        "one long table per kind of row, per-seed finals and rliable score arrays of a profile",
        analysing.export_options,
        analysing.export,
    ),
    "watch": Command(
        "the trials of a profile in progress: episodes, recent success and distance, ETA",
        analysing.watch_options,
        analysing.watch,
    ),
    "tune": Command(
        "run or resume the pre-registered tuning study (harness/protocol.py) of one or more learners",
        running.tune_options,
        running.tune,
    ),
    "heldout": Command(
        "the tuning study's held-out check: today's and the selected config of each learner on the test seeds",
        running.heldout_options,
        running.heldout,
    ),
    "ablate": Command(
        "the ablation arms at the tuning budget (harness/tuned_ablations.py), on the held-out seeds",
        running.ablate_options,
        running.ablate,
    ),
    "paper-tuned": Command(
        "the paper_tuned runs (harness/paper_tuned.py): each learner's selected configuration at the paper's budget",
        running.paper_tuned_options,
        running.paper_tuned,
    ),
    "enter": Command(
        "put one entrant through the paper-budget protocol (harness/paper_budget.py): search at 20,000 episodes, "
        "selection, reading seeds",
        running.enter_options,
        running.enter,
    ),
    "tuning": Command(
        "the tuning study as data: results/tables/tuning_*.csv and figures/tuning_search (its readings: read --all; "
        "then report rewrites the docs)",
        analysing.tuning_options,
        analysing.tuning,
    ),
    "read": Command(
        "regenerate one pre-registered reading's tables (read --list names them; read --all)",
        analysing.read_options,
        analysing.read,
    ),
    "list": Command("profiles, algorithms and complete trials", analysing.list_options, analysing.listing),
}


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command in :data:`COMMANDS`; each subcommand's ``--help`` shows its options' defaults."""
    parser = argparse.ArgumentParser(
        prog="python -m harness", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    commands = parser.add_subparsers(dest="command", required=True, parser_class=CommandParser)
    for name, command in COMMANDS.items():
        command.options(commands.add_parser(name, help=command.help))
    return parser


def main(argv: list[str] | None = None) -> int:
    """Runs one command; a damaged or inconsistent store, or a path the file system refuses (an --out that is a file,
    a full disk), is one line on stderr and exit status 2, not a traceback."""
    from .store import StoreError

    try:
        args = build_parser().parse_args(argv)
        return COMMANDS[args.command].handler(args)
    except (StoreError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
