"""The one image writer both wings use: headless (Agg) matplotlib, figures saved as PNG and PDF with no creation date,
so regenerating a figure from the same data changes no byte."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def save_figure(fig, out_dir: Path, stem: str) -> list[Path]:
    """Writes ``fig`` as ``<stem>.png`` and ``<stem>.pdf`` in ``out_dir`` and closes it."""
    paths = [out_dir / f"{stem}.png", out_dir / f"{stem}.pdf"]
    for path in paths:
        fig.savefig(path, dpi=150, metadata={"CreationDate": None} if path.suffix == ".pdf" else None)
    plt.close(fig)
    return paths


__all__ = ["plt", "save_figure"]
