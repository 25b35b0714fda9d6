"""Run configuration: a named profile (TOML in configs/) plus command-line overrides -> one frozen, typed object.
It imports no torch or pybullet (the env and learner configs are light modules), so the CLI lists profiles cheaply.

A profile file has up to four tables, the first three checked key by key against their dataclasses::

    extends = "quick"  # optional: start from another profile's values (variants for sensitivity checks)
    [train]    # TrainConfig: budget, evaluation, checkpoints
    [env]      # envs.EnvConfig overrides
    [learner]  # algorithms.LearnerConfig overrides
    [entrant]  # an outside learner's own knobs, passed on to it (names and plain values checked)

Overrides are ``section.key=value`` strings whose value is parsed as TOML (``learner.hidden_sizes=[256, 256]``).
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from algorithms.config import LearnerConfig
from envs.config import EnvConfig

from .protocol import worst_carry_on_return
from .store import config_hash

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


@dataclass(frozen=True)
class TrainConfig:
    """Budget and bookkeeping of one trial."""

    episodes: int = 1000
    """Training episodes per trial."""
    seeds: int = 5
    """Seeds a sweep runs when none are given: first_seed .. first_seed + seeds - 1."""
    first_seed: int = 0
    """The first of them (a tuning profile keeps its seeds apart from every seed of the profiles it is judged on)."""
    eval_every: int = 100
    """Episodes between evaluations of the deterministic policy (also evaluated before training)."""
    eval_episodes: int = 50
    """Size of the fixed evaluation set of targets (the same for every algorithm and seed)."""
    eval_seed: int = 20_261_213
    """Seed that draws the evaluation targets."""
    checkpoint_every: int = 100
    """Episodes between resumable checkpoints (full learner state, replay included). A trial shorter than this is
    never checkpointed: killed, it restarts (shrinking a profile with ``--set train.episodes=N`` stays easy)."""
    torch_threads: int = 1
    """torch threads per trial process: parallel trials must not oversubscribe the cores."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise TypeError(f"TrainConfig.{f.name}={value!r}: expected int")
            low = 0 if f.name in ("eval_seed", "first_seed") else 1
            if value < low:
                raise ValueError(f"TrainConfig.{f.name}={value!r}: must be >= {low}")

    @property
    def seed_range(self) -> list[int]:
        """The seeds a sweep of this profile runs when none are given."""
        return list(range(self.first_seed, self.first_seed + self.seeds))

    def to_dict(self) -> dict[str, Any]:
        """Every field, except ``first_seed`` while it is 0 (it came after trials were first stored: their configs,
        and hashes, stay as they were)."""
        values = dataclasses.asdict(self)
        return {k: v for k, v in values.items() if not (k == "first_seed" and v == 0)}


@dataclass(frozen=True)
class RunConfig:
    """Everything a trial needs besides its algorithm and seed."""

    profile: str
    train: TrainConfig
    env: EnvConfig
    learner: LearnerConfig
    entrant: tuple[tuple[str, Any], ...] = ()
    """An outside entrant's own knobs (``[entrant]``: name -> a string, number or boolean), sorted by name: part of
    a trial's identity like every other section, and left out of :meth:`to_dict` when empty, so every config from
    before it kept its hash. The harness passes them on untouched (``config.entrant_knobs``)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "entrant", _entrant_knobs(dict(self.entrant)))

    @property
    def entrant_knobs(self) -> dict[str, Any]:
        """The ``[entrant]`` section as a dict (what an outside learner's factory reads its own knobs from)."""
        return dict(self.entrant)

    def to_dict(self) -> dict[str, Any]:
        values = {
            "profile": self.profile,
            "train": self.train.to_dict(),
            "env": self.env.to_dict(),
            "learner": self.learner.to_dict(),
        }
        return values | ({"entrant": self.entrant_knobs} if self.entrant else {})

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> RunConfig:
        """Builds and validates every section; errors name the section and key. A section it does not know is
        refused, never dropped (an entrant's knobs dropped silently would be a different trial under the same name)."""
        unknown = sorted(set(values) - {"profile", *SECTIONS, "entrant"})
        if unknown:
            raise ValueError(f"unknown section(s) {', '.join(unknown)} (known: {', '.join(SECTIONS)}, entrant)")
        entrant = values.get("entrant", {})
        if not isinstance(entrant, dict):
            raise ValueError(f"[entrant] = {entrant!r}: a table of knob = value")
        sections = {name: _build(kind, values.get(name, {}), name) for name, kind in SECTIONS.items()}
        return cls(profile=values["profile"], **sections, entrant=tuple(entrant.items()))


SECTIONS = {"train": TrainConfig, "env": EnvConfig, "learner": LearnerConfig}
ENTRANT_KEY = re.compile(r"[a-z][a-z0-9_]{0,39}")


def _entrant_knobs(values: dict[str, Any]) -> tuple[tuple[str, Any], ...]:
    """``[entrant]`` checked: names of up to 40 lower-case letters, digits and '_', values a string (up to 200
    characters), a finite number or a boolean; sorted by name."""
    for key, value in values.items():
        if not isinstance(key, str) or not ENTRANT_KEY.fullmatch(key):
            raise ValueError(f"[entrant] {key!r}: a knob's name is up to 40 lower-case letters, digits and '_'")
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not (isinstance(value, bool) or (number and math.isfinite(value)) or (isinstance(value, str) and len(value) <= 200)):
            raise ValueError(f"[entrant] {key} = {value!r}: a string, a finite number or a boolean")
    return tuple(sorted(values.items()))


def _build(cls: type, values: dict[str, Any], section: str) -> Any:
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"unknown key(s) in [{section}]: {', '.join(unknown)} (known: {', '.join(sorted(known))})")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


def parse_override(text: str) -> tuple[str, str, Any]:
    """``section.key=value`` -> (section, key, TOML-parsed value), with errors that name the offending part."""
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise ValueError(f"override {text!r} must look like section.key=value (sections: {', '.join(SECTIONS)})")
    dotted, raw = text.split("=", 1)
    section, key = dotted.strip().split(".", 1)
    if section not in (*SECTIONS, "entrant"):
        raise ValueError(f"override {text!r}: unknown section {section!r} (sections: {', '.join(SECTIONS)}, entrant)")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word is a string: env.control_mode=dynamic
    return section, key, value


def _profile_values(profile: str, seen: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """A profile's tables, on top of those of the profile it ``extends`` (a top-level key), recursively."""
    path = profile_path(profile)
    if not path.exists():
        raise ValueError(f"unknown profile {profile!r}; available: {', '.join(available_profiles())}")
    if profile in seen:
        raise ValueError(f"profiles extend each other in a cycle: {' -> '.join((*seen, profile))}")
    try:
        with path.open("rb") as f:
            values = tomllib.load(f)
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not valid TOML ({error})") from None
    base = values.pop("extends", None)
    if base is not None and not isinstance(base, str):
        raise ValueError(f'{path.name}: extends = {base!r}: it names another profile, as a string (extends = "quick")')
    tables = [name for name, table in values.items() if name in (*SECTIONS, "entrant") and not isinstance(table, dict)]
    if tables:
        raise ValueError(f"{path.name}: {tables[0]} = {values[tables[0]]!r}: [{tables[0]}] is a table of keys, not a value")
    unknown = sorted(set(values) - {*SECTIONS, "entrant"})
    if unknown:
        raise ValueError(
            f"{path.name}: unknown table(s) {', '.join(unknown)} (known: {', '.join(SECTIONS)}, entrant, and the key 'extends')"
        )
    merged = _profile_values(base, (*seen, profile)) if base is not None else {}
    for section, table in values.items():
        merged.setdefault(section, {}).update(table)
    return merged


def load_run_config(profile: str, overrides: list[str] | tuple[str, ...] = ()) -> RunConfig:
    """The resolved configuration of a profile with overrides applied; refuses unknown keys and wrong types."""
    values = _profile_values(profile, ())
    for text in overrides:
        section, key, value = parse_override(text)
        values.setdefault(section, {})[key] = value
    try:
        config = RunConfig.from_dict({"profile": profile_name(profile), **values})
    except (TypeError, ValueError) as error:
        raise ValueError(f"profile {profile!r}: {error}") from error
    _check_device(config.learner.device)
    _check_crash_never_pays(config)
    return config


def _check_crash_never_pays(config: RunConfig) -> None:
    """A collision reward must be below the worst discounted return of carrying on
    (:func:`harness.protocol.worst_carry_on_return`, the one statement of that bound) for the learner's gamma:
    otherwise crashing pays, and the reward knob changed the task."""
    env, gamma = config.env, config.learner.gamma
    worst = worst_carry_on_return(env.max_step_penalty, gamma, env.max_episode_steps)
    if env.collision_reward > worst:
        raise ValueError(
            f"env.collision_reward_value={env.collision_reward_value}: a crash would pay; with gamma={gamma} carrying on "
            f"costs at most {worst:.2f}, so the collision reward must be at most that"
        )


def named_run(config: RunConfig, overrides: list[str] | tuple[str, ...] = (), name: str | None = None) -> RunConfig:
    """The config under the name its trials are stored as: ``name`` when given; else, for a run with ``--set``
    overrides, the profile's name plus the first 8 hex digits of the resolved config's hash (so such a run never lands
    among the profile's own trials, and rerunning the same overrides finds its trials again to resume); else the
    profile's own name."""
    if name is not None:
        return dataclasses.replace(config, profile=check_name(name))
    if overrides:
        return dataclasses.replace(config, profile=f"{config.profile}-{config_hash(config.to_dict())[:8]}")
    return config


def _check_device(device: str) -> None:
    """A run is refused when it is built, not when its first trial starts, if torch cannot use its device here."""
    import torch

    try:
        kind = torch.device(device).type
    except RuntimeError as error:
        raise ValueError(f"learner.device={device!r}: {error}") from None
    if kind == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"learner.device={device!r}: this torch has no usable CUDA device (torch.cuda.is_available() is False)")
