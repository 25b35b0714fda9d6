"""harness.analysis.report: the documents are rewritten atomically, whole or not at all."""

from pathlib import Path

import pandas as pd
import pytest
from harness_helpers import (
    file_size_limit,
)


def test_documents_are_written_atomically(tmp_path, monkeypatch):
    from harness.store import write_text

    doc = tmp_path / "README.md"
    doc.write_text("the old text")

    def fail(self, *args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(Path, "write_text", fail)
    with pytest.raises(OSError, match="disk full"):
        write_text(doc, "new text")
    monkeypatch.undo()
    assert doc.read_text() == "the old text" and [p.name for p in tmp_path.iterdir()] == ["README.md"]


def test_a_document_written_under_a_real_file_size_limit_keeps_its_old_text(tmp_path):
    from harness.store import write_csv, write_text

    doc, table, naive = tmp_path / "README.md", tmp_path / "final.csv", tmp_path / "naive.md"
    for path in (doc, table, naive):
        path.write_text("the old text, kept")
    with file_size_limit(16 * 1024):
        with pytest.raises(OSError):
            naive.write_text("x" * 40_000)  # the limit bites: a plain write leaves 16 KB of a 40 KB text
        with pytest.raises(OSError):
            write_text(doc, "x" * 40_000)
        with pytest.raises(OSError):
            write_csv(table, pd.DataFrame({"value": range(10_000)}))
    assert naive.stat().st_size == 16 * 1024
    assert doc.read_text() == table.read_text() == "the old text, kept"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["README.md", "final.csv", "naive.md"]  # no temporary left
