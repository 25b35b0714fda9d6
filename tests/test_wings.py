"""The harness's two wings: analysis reads files only, the import graph has no circle, every entrant is named once."""

import ast
import subprocess
import sys
import textwrap
from pathlib import Path

from harness.cast import ENTRANTS, LEARNERS, PAPER_ALGORITHMS, PEER_ENTRY_POINTS, PEERS, REFERENCES, colour, label

ROOT = Path(__file__).resolve().parents[1]
HARNESS = ROOT / "harness"
HEAVY = ("torch", "pybullet", "numba")
LIGHT = ("envs", "envs.config", "envs.rollout", "algorithms", "algorithms.config")
"""The modules of envs/ and algorithms/ the analysis wing may import: the lazy package inits and the typed configs."""


def _heavy(module: str) -> bool:
    """torch, pybullet, numba, or a module of envs/ or algorithms/ other than the light ones."""
    top, parent = module.split(".")[0], module.rsplit(".", 1)[0]
    light = module in LIGHT or (parent in LIGHT and "." in parent)  # a light module, or a name imported from one
    return top in HEAVY or (top in ("envs", "algorithms") and not light)


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """Modules a file imports at its top level or in any function (relative imports resolved)."""
    package = _module_name(path).rsplit(".", 1)[0] if path.name != "__init__.py" else _module_name(path)
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([node.module] if node.module else []))
            found.add(base)
            found |= {f"{base}.{alias.name}" for alias in node.names}
    return found


def test_analysis_imports_neither_the_running_wing_nor_torch_pybullet_learners_or_envs():
    """It may import the shared modules, the typed run config (harness.config) among them, and the light configs."""
    for path in sorted((HARNESS / "analysis").rglob("*.py")):
        bad = sorted(m for m in _imports(path) if _heavy(m) or m.startswith("harness.run"))
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_the_running_wing_and_the_shared_modules_import_nothing_from_analysis():
    """The wings stand side by side: what both need (the tuning score and selection rule, the per-seed finals, the
    success thresholds, the image writer) lives in shared modules under ``harness/``, which import no wing either."""
    shared = [p for p in HARNESS.glob("*.py") if p.name != "__main__.py"]
    for path in sorted([*(HARNESS / "run").rglob("*.py"), *shared]):
        bad = sorted(m for m in _imports(path) if m.startswith("harness.analysis"))
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"
    for path in shared:
        bad = sorted(m for m in _imports(path) if m.startswith("harness.run"))
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_the_package_inits_are_lazy_and_every_name_they_list_resolves():
    script = textwrap.dedent("""
        import sys
        import algorithms, algorithms.config, envs, envs.config, envs.rollout
        assert not [m for m in sys.modules if m.split(".")[0] in ("torch", "pybullet")], "a light import loaded torch"
        for package, extra in ((algorithms, []), (envs, ["ENV_ID"])):
            assert sorted(package.__all__) == sorted([*package._HOMES, *extra])
            assert all(getattr(package, name) is not None for name in package.__all__)
        assert "torch" in sys.modules and "pybullet" in sys.modules
    """)
    result = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]


def test_the_harness_import_graph_has_no_circle():
    modules = {_module_name(p): p for p in HARNESS.rglob("*.py")}
    graph = {name: {m for m in _imports(path) if m in modules and m != name} for name, path in modules.items()}
    for name in graph:  # a package's __init__ is imported with any of its modules; ours are empty
        graph[name] -= {m for m in graph[name] if modules[m].name == "__init__.py"}
    visiting, done = set(), set()

    def visit(node: str, trail: tuple[str, ...]) -> None:
        assert node not in visiting, f"import circle: {' -> '.join((*trail, node))}"
        if node in done:
            return
        visiting.add(node)
        for nxt in graph[node]:
            visit(nxt, (*trail, node))
        visiting.discard(node)
        done.add(node)

    for name in graph:
        visit(name, ())


def test_tables_claims_figures_report_and_check_run_with_torch_and_pybullet_unimportable(tmp_path):
    for doc in ("README.md", "paper_repro.md"):
        (tmp_path / doc).write_text((ROOT / doc).read_text())
    script = textwrap.dedent(f"""
        import sys
        from pathlib import Path

        def heavy(module):
            top = module.split(".")[0]
            return top in {HEAVY!r} or (top in ("envs", "algorithms") and module not in {LIGHT!r})

        class Block:
            def find_spec(self, name, path=None, target=None):
                if heavy(name):
                    raise ImportError(f"{{name}} is blocked")

        sys.meta_path.insert(0, Block())
        from harness.analysis.check import current_success
        from harness.analysis.claims import claims_table
        from harness.analysis.results import Results
        from harness.analysis.figures import write_figures
        from harness.analysis.report import update_documents
        from harness.analysis.tables import write_tables
        from harness.store import RUNS_DIR, TABLES_DIR

        out = Path({str(tmp_path)!r})
        assert write_tables(RUNS_DIR, "smoke", out / "tables")
        assert len(claims_table(Results.open(RUNS_DIR, "smoke")))
        assert write_figures(RUNS_DIR, "smoke", out / "figures")
        assert current_success(RUNS_DIR, "smoke")
        update_documents(TABLES_DIR, "paper", (out / "README.md", out / "paper_repro.md"))
        loaded = sorted(m for m in sys.modules if heavy(m) or m.startswith("harness.run"))
        assert not loaded, loaded
        print("analysis ran without", {HEAVY!r})
    """)
    result = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    for doc in ("README.md", "paper_repro.md"):  # the committed tables fill the committed sections: nothing changes
        assert (tmp_path / doc).read_text() == (ROOT / doc).read_text()


def test_every_learner_peer_and_reference_is_named_once_in_the_cast_with_what_builds_it():
    """One registry: a learner has a wiring and no entry point, a peer or reference an entry point and no wiring."""
    assert all((e.wiring is None) != (e.entry_point is None) for e in ENTRANTS.values())
    assert set(LEARNERS) == {a for a, e in ENTRANTS.items() if e.role in ("paper", "ablation")}
    assert set(REFERENCES) == {"scripted_ik", "random"} and set(PEERS) == set(PEER_ENTRY_POINTS) == {"sb3_ddpg", "sb3_td3"}
    assert PAPER_ALGORITHMS == ("ddpg", "ddpg_single", "maddpg", "cd_maddpg") and all(e.description for e in ENTRANTS.values())
    assert len({e.wiring for e in ENTRANTS.values() if e.wiring}) == len(LEARNERS)  # no two learners wired alike
    assert len({e.label for e in ENTRANTS.values()}) == len({e.colour for e in ENTRANTS.values()}) == len(ENTRANTS)
    assert label("my_sac") == "my_sac" and colour("my_sac") not in {e.colour for e in ENTRANTS.values()}
