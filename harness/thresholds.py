"""The success criteria as a stored env config names them: what the tolerance study varies and the figures mark,
read by both wings from a typed env config (a trial's resolved config, as ``meta.json`` records it)."""

from __future__ import annotations

from envs.config import EnvConfig

# criterion of the tolerance study -> its EnvConfig field
CRITERIA = {"horizontal_m": "success_horizontal_m", "height_max_m": "success_height_max_m", "angle_deg": "success_angle_deg"}


def thresholds_of(env: EnvConfig) -> dict[str, float]:
    """An env configuration's value of each criterion of the tolerance study."""
    return {criterion: float(getattr(env, field)) for criterion, field in CRITERIA.items()}
