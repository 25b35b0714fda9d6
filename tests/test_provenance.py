"""harness.run.provenance: reading git leaves the repository as it was, even under a full disk."""

import os
import resource
import subprocess


def test_provenance_under_a_real_file_size_limit_leaves_no_git_index_lock(tmp_path, monkeypatch):
    from harness.run import provenance

    repo = tmp_path / "repo"
    (repo / "harness").mkdir(parents=True)
    (repo / "harness" / "code.py").write_text("x = 1\n")
    git = ["git", "-C", str(repo), "-c", "user.email=t@t", "-c", "user.name=t"]
    for args in (["init", "-q"], ["add", "."], ["commit", "-qm", "code"]):
        subprocess.run([*git, *args], check=True, capture_output=True)

    def limited(*args, **kwargs):  # git itself under the limit; SIGXFSZ kills it mid-write, as it would a trial's
        return real_run(*args, preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (1, 1)), **kwargs)

    real_run, stale = subprocess.run, lambda: os.utime(repo / "harness" / "code.py", (0, 0))  # git status refreshes
    stale()
    limited(["git", "status", "--porcelain"], cwd=repo, capture_output=True)
    assert (repo / ".git" / "index.lock").exists()  # the limit bites: a plain git status leaves its lock behind
    (repo / ".git" / "index.lock").unlink()
    stale()
    monkeypatch.setattr(provenance, "REPOSITORY", repo)
    monkeypatch.setattr(provenance.subprocess, "run", limited)
    provenance.code_commit.cache_clear()
    try:
        commit = provenance.code_commit()
        assert commit != "unknown" and not commit.endswith("-dirty")
    finally:
        provenance.code_commit.cache_clear()
    assert not (repo / ".git" / "index.lock").exists()
    monkeypatch.undo()
    subprocess.run([*git, "commit", "-qm", "next", "--allow-empty"], check=True, capture_output=True)


def test_provenance_reads_git_without_its_index_lock(monkeypatch):
    from harness.run import provenance

    seen = []

    def run(command, **kwargs):
        seen.append(command)
        return subprocess.CompletedProcess(command, 0, "", "")

    monkeypatch.setattr(provenance.subprocess, "run", run)
    provenance.code_commit.cache_clear()
    provenance.code_commit()
    provenance.code_commit.cache_clear()
    assert seen and all(command[:2] == ["git", "--no-optional-locks"] for command in seen)
