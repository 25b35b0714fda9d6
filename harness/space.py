"""An entrant's search space, read from its TOML file: the knobs, each with its distribution and the config key it
sets, and the pure rules that turn a trial's knob values into config overrides, draw a trial's values, and read an
entrant's defaults (its trial 0) off a profile.

A space file is a list of knobs::

    [[knob]]
    name = "actor_lr"
    kind = "log"                 # "log" (log-uniform), "uniform" or "choice"
    low = 1e-4
    high = 3e-3                  # or, for a choice: choices = [0.9, 0.95]
    sets = "learner.actor_lr"    # the config key: learner.*, env.* or entrant.* (an outside learner's own)
    per = "nominal_steps"        # optional: the value is a fraction of the budget's env steps, or a multiple of
                                 # the worst return of carrying on ("worst_carry_on_return")
    default = 0.001              # required for entrant.* knobs (trial 0); a learner's or env's comes from the profile
    why = "Adam step of the actors"

Shared by both wings and pure (no torch, no simulator). The file is read bounded and every field checked: a space
file chooses values, never code or a place to write.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .protocol import Knob, worst_carry_on_return
from .store import read_bounded

KINDS = ("log", "uniform", "choice")
PER = ("nominal_steps", "worst_carry_on_return")
SETS = re.compile(r"(learner|env|entrant)\.[a-z][a-z0-9_]{0,39}")
FIELDS = {"name", "kind", "low", "high", "choices", "sets", "per", "default", "why"}
MAX_KNOBS = 64
MAX_BYTES = 256 * 1024
"""A space file larger than this is refused unread."""


@dataclass(frozen=True)
class SpaceKnob:
    """One searched setting of an entrant: its distribution (a :class:`harness.protocol.Knob`), the key it sets,
    how its value maps onto that key, and its default where the profile has none."""

    knob: Knob
    sets: str
    per: str | None = None
    default: Any = None

    @property
    def name(self) -> str:
        return self.knob.name


@dataclass(frozen=True)
class Space:
    """An entrant's knobs, in the file's order (the order a trial's values are drawn in)."""

    path: str
    knobs: tuple[SpaceKnob, ...]

    def __len__(self) -> int:
        return len(self.knobs)


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def load_space(path: Path) -> Space:
    """The space in ``path``; a ValueError naming the file, the knob and what is wrong."""
    where = Path(path).name
    try:
        values = tomllib.loads(read_bounded(Path(path), MAX_BYTES).decode())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"{where}: not valid TOML ({error})") from None
    knobs = values.get("knob")
    if set(values) - {"knob"} or not isinstance(knobs, list) or not knobs or len(knobs) > MAX_KNOBS:
        raise ValueError(f"{where}: a space file is 1 to {MAX_KNOBS} [[knob]] tables and nothing else")
    parsed = [_knob(where, i, k) for i, k in enumerate(knobs)]
    names = [k.name for k in parsed]
    if len(set(names)) < len(names) or len({k.sets for k in parsed}) < len(parsed):
        raise ValueError(f"{where}: two knobs share a name or a key")
    return Space(str(path), tuple(parsed))


def _knob(where: str, i: int, table: Any) -> SpaceKnob:
    if not isinstance(table, dict):
        raise ValueError(f"{where}: knob {i} is not a table")
    name = table.get("name")
    if not isinstance(name, str) or not re.fullmatch(r"[a-z][a-z0-9_]{0,39}", name):
        raise ValueError(f"{where}: knob {i}: name {name!r} is not up to 40 lower-case letters, digits and '_'")
    fail = f"{where}: knob {name}"
    if set(table) - FIELDS:
        raise ValueError(f"{fail}: unknown field(s) {', '.join(sorted(set(table) - FIELDS))}")
    kind, sets, per = table.get("kind"), table.get("sets"), table.get("per")
    if kind not in KINDS:
        raise ValueError(f"{fail}: kind {kind!r} is not one of {', '.join(KINDS)}")
    if not isinstance(sets, str) or not SETS.fullmatch(sets):
        raise ValueError(f"{fail}: sets {sets!r} is not learner.<key>, env.<key> or entrant.<key>")
    if per is not None and per not in PER:
        raise ValueError(f"{fail}: per {per!r} is not one of {', '.join(PER)}")
    if kind == "choice":
        choices = table.get("choices")
        plain = isinstance(choices, list) and all(_number(c) or isinstance(c, (str, bool)) for c in choices)
        if not plain or not 1 <= len(choices) <= 64 or {"low", "high"} & set(table):
            raise ValueError(f"{fail}: a choice has 1 to 64 plain choices and no low or high")
        knob = Knob(name, kind, choices=tuple(choices), sets=sets, why=str(table.get("why", "")))
    else:
        low, high = table.get("low"), table.get("high")
        if not (_number(low) and _number(high) and low < high) or "choices" in table or (kind == "log" and low <= 0):
            raise ValueError(f"{fail}: a {kind} knob has finite numbers low < high (positive for log) and no choices")
        knob = Knob(name, kind, float(low), float(high), sets=sets, why=str(table.get("why", "")))
    default = table.get("default")
    if sets.startswith("entrant.") and (default is None or not knob.contains(default)):
        raise ValueError(f"{fail}: an entrant's knob needs a default inside its range (trial 0)")
    return SpaceKnob(knob, sets, per, default)


def sample(space: Space, sampler_seed: int, trial: int) -> dict[str, Any]:
    """Trial ``trial``'s knob values: each knob in the file's order from ``numpy.random.default_rng([sampler_seed,
    trial])`` (log-uniform, uniform, or a uniform choice). A trial's values depend on its number alone, so a search
    resumed after a kill draws what it would have drawn."""
    rng = np.random.default_rng([sampler_seed, trial])
    values: dict[str, Any] = {}
    for entry in space.knobs:
        k = entry.knob
        if k.kind == "choice":
            values[k.name] = k.choices[int(rng.integers(len(k.choices)))]
        elif k.kind == "log":
            values[k.name] = float(math.exp(rng.uniform(math.log(k.low), math.log(k.high))))
        else:
            values[k.name] = float(rng.uniform(k.low, k.high))
    return values


def _factor(entry: SpaceKnob, config: Any, gamma: float) -> float:
    """What a knob's value is multiplied by to give its key's value under ``config`` (a RunConfig)."""
    env = config.env
    if entry.per == "nominal_steps":
        return float(config.train.episodes * env.max_episode_steps)
    if entry.per == "worst_carry_on_return":
        return worst_carry_on_return(env.max_step_penalty, gamma, env.max_episode_steps)
    return 1.0


def _gamma(space: Space, values: dict[str, Any], config: Any) -> float:
    chosen = [values[k.name] for k in space.knobs if k.sets == "learner.gamma"]
    return float(chosen[0]) if chosen else float(config.learner.gamma)


def overrides(space: Space, values: dict[str, Any], config: Any) -> list[str]:
    """``section.key=value`` overrides of a trial's knob values on ``config`` (a RunConfig): fractions of the
    budget's nominal env steps rounded to a step; a multiple of the worst return of carrying on (for the trial's
    gamma) rounded to 0.01 towards a crash that still never pays; the others as they are."""
    gamma = _gamma(space, values, config)
    out = []
    for entry in space.knobs:
        value = values[entry.name]
        if entry.per == "nominal_steps":
            value = round(value * _factor(entry, config, gamma))
        elif entry.per == "worst_carry_on_return":
            worst = _factor(entry, config, gamma)
            value = round(value * worst, 2)
            if value > worst:  # rounded up past the bound: down instead, so a crash still never pays
                value = math.floor(values[entry.name] * worst * 100) / 100
        out.append(f'{entry.sets}="{value}"' if isinstance(value, str) else f"{entry.sets}={value!r}")
    return out


def defaults(space: Space, config: Any) -> dict[str, Any]:
    """The entrant's default (its trial 0) as knob values: a learner's or env's key read off ``config`` (a derived
    one divided back), an entrant's knob its file's default. A ValueError where a default lies outside its range."""
    gamma = float(config.learner.gamma)
    values = {}
    for entry in space.knobs:
        if entry.sets.startswith("entrant."):
            values[entry.name] = entry.default
            continue
        section, key = entry.sets.split(".")
        part = getattr(config, section)
        attribute = "collision_reward" if entry.sets == "env.collision_reward_value" else key
        value = getattr(part, attribute)
        values[entry.name] = value / _factor(entry, config, gamma) if entry.per else value
    outside = [f"{n}={v!r} ({k.knob.describe()})" for (n, v), k in zip(values.items(), space.knobs) if not k.knob.contains(v)]
    if outside:
        raise ValueError(f"{Path(space.path).name}: the defaults lie outside the space: {'; '.join(outside)}")
    return values
