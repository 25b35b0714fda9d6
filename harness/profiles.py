"""Where the profiles live (``configs/<name>.toml``) and which exist: a listing that needs no simulator or torch."""

from __future__ import annotations

import re
from pathlib import Path

CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,99}")
"""At most 100 characters: a name is a folder of the store, and file systems limit a folder's name (255 bytes)."""


def check_name(profile: str) -> str:
    """A profile name: letters, digits, '_' and '-' (it names a folder of the store, so it may not reach outside)."""
    if not NAME.fullmatch(profile):
        raise ValueError(
            f"profile {profile!r}: a name is up to 100 letters, digits, '_' and '-'; give a TOML file as a path ending in .toml"
        )
    return profile


def profile_path(profile: str) -> Path:
    """``configs/<name>.toml``, or the file itself when ``profile`` is a path ending in ``.toml``."""
    if profile.endswith(".toml"):
        return Path(profile)
    return CONFIG_DIR / f"{check_name(profile)}.toml"


def profile_name(profile: str) -> str:
    """The name results are stored under: the name itself, or an explicit TOML file's stem."""
    return check_name(Path(profile).stem if profile.endswith(".toml") else profile)


def available_profiles() -> list[str]:
    return sorted(p.stem for p in CONFIG_DIR.glob("*.toml"))
