"""What the commands' options accept (seeds, learners, profiles, arms) and the options several commands share; a bad
value is one line from argparse, never a traceback."""

from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path

from .. import tuned_ablations
from ..cast import ABLATIONS, ENTRANTS, PAPER_ALGORITHMS, PEER_ENTRY_POINTS, PEERS
from ..config import available_profiles, check_name
from ..store import RUNS_DIR, TABLES_DIR

ARM_NAMES = tuple(arm.name for arm in tuned_ablations.ARMS)
ROOT = Path(__file__).resolve().parents[2]
FIGURES_DIR = ROOT / "figures"
BUILD_DIR = ROOT / "build"


MAX_SEED, MAX_SEEDS = 2**31 - 1, 10_000
"""The largest seed (numpy, torch and the simulator all take it) and the most seeds one range may name."""


def parse_seeds(text: str) -> list[int]:
    """'0-4' -> [0..4]; '0,3,7' -> [0, 3, 7]; ranges and lists combine: '0-2,9'."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            if "-" in part:
                low, high = (int(v) for v in part.split("-", 1))
                if high < low or high - low >= MAX_SEEDS:
                    raise argparse.ArgumentTypeError(f"a seed range holds 1 to {MAX_SEEDS:,} seeds, got {part!r}")
                seeds.extend(range(low, high + 1))
            else:
                seeds.append(int(part))
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds must look like 0-4 or 0,3,7 (non-negative), got {text!r}") from None
    if any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"seeds must be distinct and non-negative, got {text!r}")
    if any(s > MAX_SEED for s in seeds):
        raise argparse.ArgumentTypeError(f"seeds must be at most {MAX_SEED:,} (every generator takes them), got {text!r}")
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
    from ..run.agents import entrant_id, load_factory

    try:
        load_factory(entry_point)
        name = check_name(entrant_id(entry_point))
    except ValueError as error:
        hint = " (the peers need the optional extra: pip install -e .[peers])" if peer else ""
        raise argparse.ArgumentTypeError(f"{error}{hint}") from None
    if name in ENTRANTS and not peer:
        raise argparse.ArgumentTypeError(f"{entry_point!r}: its name {name!r} is a registered entrant's; rename the factory")
    return entry_point


def tuned_algos(text: str) -> list[str]:
    """Comma list of the paper's four: the learners the tuning study, its held-out check and paper_tuned cover."""
    algos = [a.strip() for a in text.split(",") if a.strip()]
    unknown = [a for a in algos if a not in PAPER_ALGORITHMS]
    if unknown or not algos:
        raise argparse.ArgumentTypeError(
            f"the tuning study covers {', '.join(PAPER_ALGORITHMS)}; not {', '.join(unknown) or text!r}"
        )
    return algos


def arms(text: str) -> list[str]:
    """'all' or a comma list of the pre-registered ablation arms (harness/tuned_ablations.py)."""
    names = list(ARM_NAMES) if text == "all" else [a.strip() for a in text.split(",") if a.strip()]
    unknown = [a for a in names if a not in ARM_NAMES]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f"the pre-registered arms are {', '.join(ARM_NAMES)}; not {', '.join(unknown) or text!r}"
        )
    return names


def profile_name(text: str) -> str:
    try:
        return check_name(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _profile_name_or_file(text: str) -> str:
    return text if text.endswith(".toml") else profile_name(text)


def profile_arg(parser: argparse.ArgumentParser, files: bool = False) -> None:
    """``--profile``: a name from configs/ (``files``: or a TOML file given by its path)."""
    kind = _profile_name_or_file if files else profile_name
    where = " or a path to a .toml file" if files else ""
    parser.add_argument("--profile", type=kind, default="quick", help=f"one of: {', '.join(available_profiles())}{where}")


def root_arg(parser: argparse.ArgumentParser) -> None:
    """``--root``: the results store a command reads or writes."""
    parser.add_argument("--root", type=Path, default=RUNS_DIR, help="results store root")


def out_arg(parser: argparse.ArgumentParser, where: str) -> None:
    """``--out``: where a command writes, when not told (:func:`outputs`)."""
    parser.add_argument("--out", type=Path, default=None, help=f"default: {where}")


def learner_arg(parser: argparse.ArgumentParser) -> None:
    """``--learner``: an outside learner whose stored trials may be rolled out (a store never names code to run)."""
    parser.add_argument(
        "--learner",
        dest="trusted",
        action="append",
        default=[],
        metavar="PACKAGE.MODULE:FACTORY",
        help="an outside learner whose stored trials may be rolled out: its code is imported only when named here",
    )


def positive_seconds(text: str) -> float:
    """A finite number of seconds, at least 0 (``watch --every``): ``nan`` and ``inf`` are refused in one line."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 0 <= value <= 86_400):
        raise argparse.ArgumentTypeError(f"seconds between 0 and 86,400, got {text!r}")
    return value


def plan_args(parser: argparse.ArgumentParser, dry_run: bool = True) -> None:
    """The options every command that trains has: print the plan only, or go on past the cost that asks first."""
    if dry_run:
        parser.add_argument("--dry-run", action="store_true", help="print the plan and its cost estimate, train nothing")
    parser.add_argument(
        "--yes", action="store_true", help="train even when the estimate is over 2 core-hours (without it: stop and say)"
    )


def preregistered_run_args(parser: argparse.ArgumentParser, seeds: str, stack: int) -> None:
    """The options of a command that trains pre-registered runs: which seeds, how many processes and seeds each."""
    parser.add_argument("--seeds", type=parse_seeds, default=None, help=seeds)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--stack", type=int, default=stack, help="seeds per process")
    parser.add_argument("--no-progress", action="store_true")
    plan_args(parser)
    root_arg(parser)


def outputs(args: argparse.Namespace, figures: bool = False) -> tuple[Path, Path]:
    """Where a command writes its tables and (``--out``) its tables or ``figures``, when not told: beside the committed
    results for the default store, else inside the given ``--root`` (``<root>/tables``, ``<root>/figures``): nothing
    is written outside ``--root`` or ``--out``."""
    default = args.root == RUNS_DIR
    tables = TABLES_DIR if default else args.root / "tables"
    if args.out is not None:
        return tables, args.out
    if figures:
        return tables, FIGURES_DIR if default else args.root / "figures"
    return tables, tables


def fail(message: str) -> int:
    """A usage error the parser cannot see: one line on stderr, exit status 2."""
    print(f"error: {message}", file=sys.stderr)
    return 2


def seeds_within(seeds: list[int], allowed: tuple[int, ...]) -> bool:
    """Whether every seed is a pre-registered one; else one line on stderr."""
    outside = sorted(set(seeds) - set(allowed))
    if outside:
        fail(f"--seeds must be of {allowed[0]}-{allowed[-1]}, not {', '.join(map(str, outside))}")
    return not outside


def sweep_stopped(stop: KeyboardInterrupt) -> int:
    """A sweep stopped by Ctrl-C or SIGTERM: one line on what is kept, and the shell's status for the signal."""
    signum = getattr(stop, "signum", signal.SIGINT)
    print(
        f"\n{signal.Signals(signum).name}: sweep stopped; finished trials are kept, and rerunning the same command "
        "resumes the others from their last checkpoints",
        file=sys.stderr,
    )
    return 128 + signum


class DefaultsFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Appends an option's default to its help, unless it has none (None) or the help already says what it is."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        return text if action.default is None or "default" in text else super()._get_help_string(action)


class CommandParser(argparse.ArgumentParser):
    """A subcommand's parser: ``--help`` shows every option's default."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", DefaultsFormatter)
        super().__init__(*args, **kwargs)
