"""The one image writer both wings use: headless (Agg) matplotlib, figures saved as PNG and PDF with no creation date,
so regenerating a figure from the same data changes no byte."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def save_figure(fig, out_dir: Path, stem: str) -> list[Path]:
    """Writes ``fig`` as ``<stem>.png`` and ``<stem>.pdf`` in ``out_dir`` (each through the store's one writer: a
    full disk leaves the old file, a planted link is refused) and closes it."""
    from .store import atomic_write

    paths = [Path(out_dir) / f"{stem}.png", Path(out_dir) / f"{stem}.pdf"]
    try:
        for path in paths:
            metadata = {"CreationDate": None} if path.suffix == ".pdf" else None
            atomic_write(path, lambda tmp, f=path.suffix[1:], m=metadata: fig.savefig(tmp, dpi=150, format=f, metadata=m))
    finally:
        plt.close(fig)
    return paths


__all__ = ["plt", "save_figure"]
