"""The success criteria as a stored env config names them: what the tolerance study varies and the figures mark,
read by both wings from a trial's resolved env config (a ``meta.json`` section)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

# criterion of the tolerance study -> its EnvConfig field
CRITERIA = {"horizontal_m": "success_horizontal_m", "height_max_m": "success_height_max_m", "angle_deg": "success_angle_deg"}


def thresholds_of(env: Mapping[str, Any]) -> dict[str, float]:
    """An env configuration's value of each criterion of the tolerance study."""
    return {criterion: float(env[field]) for criterion, field in CRITERIA.items()}
