"""Where the profiles live (``configs/<name>.toml``) and which exist: a listing that needs no simulator or torch."""

from __future__ import annotations

from pathlib import Path

CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"


def profile_path(profile: str) -> Path:
    return CONFIG_DIR / f"{profile}.toml"


def available_profiles() -> list[str]:
    return sorted(p.stem for p in CONFIG_DIR.glob("*.toml"))
