"""The analysing wing's commands (they read files only, needing neither torch nor pybullet), and the store's own
(verify, migrate, list): one ``<command>_options(parser)`` and one ``<command>(args) -> exit status`` each."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..cast import ENTRANTS
from ..config import available_profiles
from ..store import RESULTS_DIR, RUNS_DIR, TABLES_DIR, write_text
from .options import BUILD_DIR, FIGURES_DIR, fail, out_arg, outputs, positive_seconds, profile_arg, profile_name, root_arg


def aggregate_options(parser: argparse.ArgumentParser) -> None:
    _results_options(parser)


def figures_options(parser: argparse.ArgumentParser) -> None:
    _results_options(parser)
    parser.add_argument("--x", dest="x_axis", choices=["episode", "env_steps"], default="episode", help="x axis of figures 5-9")


def _results_options(parser: argparse.ArgumentParser) -> None:
    profile_arg(parser)
    root_arg(parser)
    out_arg(parser, "results/tables or figures/, or <root>/tables or <root>/figures")
    parser.add_argument(
        "--beside",
        type=Path,
        default=None,
        help="another store whose trials of the profile join these (e.g. results/runs: your learner beside the "
        "committed built-ins, nothing copied); the two must have run the same configuration",
    )


def aggregate(args: argparse.Namespace) -> int:
    """A profile's result tables (results/tables/<profile>_*.csv and .md, or under --root)."""
    from ..analysis.tables import write_result_tables

    return _from_results(args, lambda results, tables, out: write_result_tables(results, out))


def figures(args: argparse.Namespace) -> int:
    """A profile's figures 5-9 and tolerance figure, drawn from its files."""
    from ..analysis.figures import draw_figures

    return _from_results(args, lambda results, tables, out: draw_figures(results, out, tables, args.x_axis), figures=True)


def _from_results(args: argparse.Namespace, write, figures: bool = False) -> int:
    """Opens the profile's results (with ``--beside``, joined by another store's) and prints what ``write`` wrote."""
    from ..analysis.results import Results

    tables, out = outputs(args, figures)
    results = Results.open(args.root, args.profile)
    if args.beside is not None:
        if args.beside.resolve() == Path(args.root).resolve() or out.resolve() in (TABLES_DIR.resolve(), FIGURES_DIR.resolve()):
            return fail("--beside needs a --root of your own (its tables and figures go there)")
        try:
            results = results.beside(Results.open(args.beside, args.profile))
        except ValueError as error:
            return fail(str(error))
    for path in write(results, tables, out):
        print(path)
    return 0


def sensitivity_options(parser: argparse.ArgumentParser) -> None:
    root_arg(parser)
    out_arg(parser, "results/tables, or <root>/tables")


def sensitivity(args: argparse.Namespace) -> int:
    from ..analysis.studies import write_sensitivity

    for path in write_sensitivity(args.root, outputs(args)[1]):
        print(path)
    return 0


def report_options(parser: argparse.ArgumentParser) -> None:
    profile_arg(parser)
    parser.add_argument(
        "--tables", type=Path, default=None, help="where the tables are (default: results/tables, or <root>/tables)"
    )
    parser.add_argument("--root", type=Path, default=RUNS_DIR, help="where the trials are (default: results/runs)")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="write the filled README.md and paper_repro.md here (default with another --root: that root)",
    )


def report(args: argparse.Namespace) -> int:
    """Rewrites the generated sections of README.md and paper_repro.md (or, with --out, of copies) from the tables."""
    from ..analysis.report import DOCUMENTS, update_documents

    documents = DOCUMENTS
    own = args.root.resolve() != RUNS_DIR.resolve()  # a store of one's own: nothing is written outside it unless told
    if args.tables is None:
        args.tables = args.root / "tables" if own else TABLES_DIR
    if args.out is None and own:
        args.out = args.root
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        for doc in DOCUMENTS:  # copied through the one writer: a link planted at the copy's name is refused
            write_text(args.out / doc.name, doc.read_text())
        documents = tuple(args.out / doc.name for doc in DOCUMENTS)
    elif args.tables.resolve() != TABLES_DIR.resolve():
        return fail(
            "report --tables DIR would fill the committed README.md and paper_repro.md with other tables' numbers; "
            "add --out DIR for filled copies"
        )
    shared = args.tables.resolve() == TABLES_DIR.resolve()  # the other profiles' sections need the committed tables
    for path in update_documents(args.tables, args.profile, documents, shared, args.root):
        print(f"updated {path}")
    return 0


def tuning_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--root", type=Path, default=None, help="study files (default: results/tuning)")
    parser.add_argument(
        "--tables", type=Path, default=None, help="where the tables go (default: results/tables, or <root>/tables)"
    )
    out_arg(parser, "figures/, or <root>/figures")


def tuning(args: argparse.Namespace) -> int:
    """The tuning study's tables and figure (the held-out check's tables with them); the readings that follow from it
    are ``read``'s, the documents' sections ``report``'s."""
    from ..analysis.tuning import write_tuning
    from ..study import TUNING_ROOT

    root = args.root or TUNING_ROOT
    own = args.root is not None and Path(args.root).resolve() != TUNING_ROOT.resolve()  # a study of one's own
    tables = args.tables or (root / "tables" if own else TABLES_DIR)
    figures = args.out or (root / "figures" if own else FIGURES_DIR)
    tables.mkdir(parents=True, exist_ok=True)
    for path in write_tuning(root, tables, figures):
        print(path)
    if not own:
        print("the readings that follow: python -m harness read --all; the documents: python -m harness report --profile paper")
    return 0


def read_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", nargs="?", default=None, help="the reading (read --list names them)")
    parser.add_argument("--list", action="store_true", help="the readings and what each reads")
    parser.add_argument("--all", action="store_true", help="every reading, in the order listed")
    parser.add_argument("--tables", type=Path, default=TABLES_DIR, help="where its tables go")
    parser.add_argument("--no-figures", action="store_true", help="tables only (seconds)")


def read(args: argparse.Namespace) -> int:
    """Regenerates one pre-registered reading's tables (and figures) from the committed store: nothing else. A
    reading whose runs are not all in writes nothing and says so."""
    from ..analysis.readings import READINGS, Folders
    from ..analysis.readings import read as read_one

    if args.list:
        for reading in READINGS.values():
            print(f"{reading.name:13s} {reading.what}")
        return 0
    names = list(READINGS) if args.all else [args.name]
    if names == [None]:
        return fail(f"name a reading ({', '.join(READINGS)}), or --all, or --list")
    if args.name is not None and args.all:
        return fail("read NAME or read --all, not both")
    args.tables.mkdir(parents=True, exist_ok=True)
    from .. import calibration

    folders = Folders(RUNS_DIR, args.tables, None if args.no_figures else FIGURES_DIR, RESULTS_DIR / calibration.ROOT)
    for name in names:
        try:
            paths = read_one(name, folders)
        except ValueError as error:
            return fail(str(error))
        print(f"{name}: " + (", ".join(p.name for p in paths) if paths else "nothing written (its runs are not all in)"))
    return 0


def check_options(parser: argparse.ArgumentParser) -> None:
    profile_arg(parser)
    root_arg(parser)
    parser.add_argument("--baseline", type=Path, default=None, help="default: results/baselines/<profile>.json")
    parser.add_argument("--write-baseline", action="store_true", help="regenerate the baseline from the current results")


def check(args: argparse.Namespace) -> int:
    from ..analysis.check import run_check

    baseline = args.baseline or RESULTS_DIR / "baselines" / f"{args.profile}.json"
    return run_check(args.root, args.profile, baseline, write=args.write_baseline)


def compare_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("fresh", type=Path, help="the store of the fresh trials (a --root you trained into)")
    parser.add_argument("--against", type=Path, default=RUNS_DIR, help="the committed store")


def compare(args: argparse.Namespace) -> int:
    """Fresh trials beside the committed ones; exit status 1 when any differs beyond what the CPU kinds explain."""
    from ..analysis.compare import compare_markdown, compare_stores, unfinished_trials

    if not args.fresh.is_dir():
        return fail(f"{args.fresh} is not a directory: give the --root you trained into")
    table = compare_stores(args.fresh, args.against)
    if table.empty:
        return fail(f"no finished trials under {args.fresh}")
    print(compare_markdown(table, unfinished_trials(args.fresh)), end="")
    return 1 if (table["verdict"] == "differs").any() else 0


def export_options(parser: argparse.ArgumentParser) -> None:
    profile_arg(parser)
    root_arg(parser)
    out_arg(parser, "build/export/<profile>")


def export(args: argparse.Namespace) -> int:
    from ..analysis.export import export_profile

    paths, left_out = export_profile(args.root, args.profile, args.out or BUILD_DIR / "export" / args.profile)
    for line in [*map(str, paths), *left_out]:
        print(line)
    return 0


def watch_options(parser: argparse.ArgumentParser) -> None:
    profile_arg(parser, files=True)
    root_arg(parser)
    parser.add_argument(
        "--every", type=positive_seconds, default=0.0, help="refresh every this many seconds until Ctrl-C (0: once)"
    )


def watch(args: argparse.Namespace) -> int:
    """The trials of a profile in progress, once or every ``--every`` seconds."""
    from ..analysis.live import running_trials

    profile = Path(args.profile).stem
    if not (args.root / profile).is_dir() and profile not in available_profiles():
        return fail(f"no profile and no trials named {profile!r} under {args.root}")
    while True:
        table = running_trials(args.root, profile)
        print(f"{profile}: {len(table)} trial(s) in progress under {args.root / profile}")
        if len(table):
            print(table.to_string(index=False, float_format=lambda v: f"{v:.3g}", na_rep="-"))
        if args.every <= 0:
            return 0
        time.sleep(args.every)


def verify_options(parser: argparse.ArgumentParser) -> None:
    profile_arg(parser, files=True)
    root_arg(parser)
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE")
    parser.add_argument("--name", type=profile_name, default=None, help="the name the trials are stored under (as for run)")


def verify(args: argparse.Namespace) -> int:
    """Every complete trial against its manifest and, for a profile, against the profile's config as it is now."""
    from ..config import load_run_config, named_run
    from ..store import completed_trials, stale_trials

    if not args.profile.endswith(".toml") and args.profile not in available_profiles():  # a run stored under a name
        trials = completed_trials(args.root, args.profile)  # every manifest and file verified on the way
        if not trials:
            return fail(f"no profile and no trials named {args.profile!r} under {args.root}")
        print(f"{len(trials)} complete trial(s) of {args.profile!r} verified against their manifests (no profile file)")
        return 0
    config = named_run(load_run_config(args.profile, args.overrides), args.overrides, args.name)
    trials = completed_trials(args.root, config.profile)  # every manifest and file verified on the way
    if not trials:
        return fail(f"no complete trials of {config.profile!r} under {args.root}: nothing to verify")
    print(f"{len(trials)} complete trial(s) of {config.profile!r} verified against their manifests")
    stale = stale_trials(trials, config.to_dict())
    if stale:
        fail(f"{len(stale)} trial(s) ran with another config than the profile's now: {', '.join(stale)}")
        return 1
    return 0


def migrate_options(parser: argparse.ArgumentParser) -> None:
    root_arg(parser)


def migrate(args: argparse.Namespace) -> int:
    from ..store import migrate

    print(f"wrote {len(migrate(args.root))} manifest(s) under {args.root}")
    return 0


def list_options(parser: argparse.ArgumentParser) -> None:
    root_arg(parser)


def listing(args: argparse.Namespace) -> int:
    """Profiles, entrants and each profile's complete trials."""
    from ..store import completed_trials

    print("profiles:", ", ".join(available_profiles()))
    for entrant in ENTRANTS.values():
        print(f"  {entrant.id:20s} {entrant.label:22s} {entrant.description}")
    for profile in available_profiles():
        print(f"{profile}: {len(completed_trials(args.root, profile))} complete trial(s)")
    return 0
