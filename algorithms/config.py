"""Hyperparameters of the learners: one frozen, validated dataclass shared by every algorithm.

The paper gives none of these; each default names the reference it follows (see paper_repro.md).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

ADDED_LATER = {
    "actor_output_init": 0.0,
    "action_l2": 0.0,
    "forward_normalization": "running",
    "update": "reference",
}  # field -> its default (see LearnerConfig.to_dict)


PRIORITIES = (None, "td", "curiosity")
UPDATES = ("reference", "compiled")
"""The two ways a learner's gradient step runs (``LearnerConfig.update``)."""


@dataclass(frozen=True)
class Wiring:
    """How a variant wires the one core (:mod:`algorithms.learner`): all that tells DDPG, DDPG-Single, MADDPG,
    CD-MADDPG and the ablations apart. The harness's cast (``harness/cast.py``) names each variant's wiring."""

    multi_agent: bool
    """One agent per joint on agent observations (True) or one agent on the global observation (False)."""
    centralized_critic: bool
    """Critics see the global state and every agent's action (CTDE)."""
    priority: str | None = None
    """Replay priority: None (uniform), 'td' (|TD error|) or 'curiosity' (forward-model residual)."""

    def __post_init__(self) -> None:
        if self.priority not in PRIORITIES:
            raise ValueError(f"priority must be None, 'td' or 'curiosity', got {self.priority!r}")


@dataclass(frozen=True)
class LearnerConfig:
    """Settings of the off-policy core. Steps count environment steps."""

    hidden_sizes: tuple[int, ...] = (64, 64)
    """Hidden ReLU layers of every actor and critic (MADDPG paper: 2 x 64)."""
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    """Adam step sizes (original DDPG: 1e-4 / 1e-3; TD3's DDPG: 1e-3 / 1e-3 in its paper)."""
    gamma: float = 0.95
    """Discount (MADDPG paper): an effective horizon of 1 / (1 - gamma) = 20 steps; the task's scripted reach takes about 15."""
    tau: float = 0.01
    """Soft target update rate (MADDPG paper)."""
    batch_size: int = 256
    buffer_size: int = 1_000_000
    """Replay capacity in transitions (DDPG, MADDPG: 1e6)."""
    warmup_steps: int = 2_000
    """Uniform random actions and no updates before this many steps."""
    train_every: int = 10
    """Env steps between update rounds: one gradient step per 10 env steps, the densest such schedule whose
    `paper` sweep fits 24 h on 2 cores (paper_repro.md, update schedule; compared on `quick` with 4 and 100)."""
    gradient_steps: int = 1
    """Gradient steps per update round."""
    noise_sigma_start: float = 0.2
    noise_sigma_end: float = 0.05
    noise_decay_steps: int = 100_000
    """Gaussian exploration noise (action units), decayed linearly over this many steps (TD3 uses a constant 0.1)."""
    grad_clip_norm: float = 0.5
    """Per-network gradient-norm clip (MADDPG code: 0.5); 0 turns clipping off (norms are still recorded)."""
    actor_others: Literal["replay", "current"] = "replay"
    """MADDPG actor loss: the other agents' actions from the replay batch (the paper's form) or from their current policies."""
    per_alpha: float = 0.6
    per_beta_start: float = 0.4
    per_beta_steps: int = 100_000
    """PER (Schaul et al. 2016): P ~ (score + eps)^alpha; IS exponent beta annealed linearly to 1 over this many steps."""
    per_eps: float = 0.01
    """Added to every score before the exponent (Curious Replay's 0.01; residuals are O(1e-3..1))."""
    forward_hidden_sizes: tuple[int, ...] = (64, 64)
    forward_lr: float = 1e-3
    """The curiosity forward model: f(s, a) -> s' - s, trained on every sampled batch."""
    forward_normalization: Literal["running", "none"] = "running"
    """Its inputs and targets standardized by running statistics of every stored transition (ICM's advice), or raw:
    the residual that becomes a priority is then measured in the state's own units."""
    actor_output_init: float = 0.0
    """Bound b of a small uniform init U(-b, b) of each actor's last layer (DDPG paper: 3e-3); 0 keeps PyTorch's
    default, U(-1/sqrt(fan_in), 1/sqrt(fan_in))."""
    action_l2: float = 0.0
    """Weight of a penalty on the actors' mean squared pre-tanh outputs in the actor loss (keeps them out of the
    saturated range of tanh); 0 adds nothing."""
    update: Literal["reference", "compiled"] = "reference"
    """How the gradient step runs (:mod:`algorithms.step`, one function either way): ``reference`` eagerly, giving
    the bits every committed trial was trained with; ``compiled`` under ``torch.compile`` (faster; its bits depend
    on the torch and compiler versions, the thread count and the CPU). Part of a trial's identity."""
    divergence_check_every: int = 1000
    """Updates between checks that every parameter is finite (losses are checked at every update)."""
    device: str = "cpu"

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Refuses wrong types and impossible values, naming the field."""
        for f in dataclasses.fields(self):
            value, expected = getattr(self, f.name), type(f.default)
            numeric = expected is float and isinstance(value, (int, float))
            if isinstance(value, bool) or not (numeric or isinstance(value, expected)):
                raise TypeError(f"LearnerConfig.{f.name}={value!r}: expected {expected.__name__}")
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"LearnerConfig.{f.name}={value!r}: must be finite")

        def need(ok: bool, field: str, why: str) -> None:
            if not ok:
                raise ValueError(f"LearnerConfig.{field}={getattr(self, field)!r}: {why}")

        for name in ("hidden_sizes", "forward_hidden_sizes"):
            sizes = getattr(self, name)
            widths = all(isinstance(h, int) and not isinstance(h, bool) and h >= 1 for h in sizes)
            need(len(sizes) >= 1 and widths, name, "needs positive int widths (true is not a width)")
        for name in ("actor_lr", "critic_lr", "forward_lr", "per_eps"):
            need(getattr(self, name) > 0, name, "must be > 0")
        for name in ("grad_clip_norm", "actor_output_init", "action_l2"):
            need(getattr(self, name) >= 0, name, "must be >= 0 (0: off)")
        need(0 <= self.gamma < 1, "gamma", "must be in [0, 1)")
        need(0 < self.tau <= 1, "tau", "must be in (0, 1]")
        for name in ("batch_size", "buffer_size", "train_every", "gradient_steps", "divergence_check_every"):
            need(getattr(self, name) >= 1, name, "must be >= 1")
        need(self.buffer_size >= self.batch_size, "buffer_size", "must hold at least one batch")
        for name in ("warmup_steps", "noise_decay_steps", "per_beta_steps"):
            need(getattr(self, name) >= 0, name, "must be >= 0")
        need(self.noise_sigma_start >= 0 and self.noise_sigma_end >= 0, "noise_sigma_start", "noise must be >= 0")
        need(self.actor_others in ("replay", "current"), "actor_others", "must be 'replay' or 'current'")
        need(self.forward_normalization in ("running", "none"), "forward_normalization", "must be 'running' or 'none'")
        need(self.update in UPDATES, "update", "must be 'reference' or 'compiled'")
        need(self.per_alpha >= 0, "per_alpha", "must be >= 0")
        need(0 <= self.per_beta_start <= 1, "per_beta_start", "must be in [0, 1]")
        need(self.device == "cpu" or self.device.startswith("cuda"), "device", "must be 'cpu' or 'cuda[:N]'")

    def replace(self, **changes: Any) -> LearnerConfig:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Every field, except those added after trials were first stored (:data:`ADDED_LATER`) while they hold their
        default: a trial's resolved config, and so its hash, stays what it was when such a field did not exist."""
        values = dataclasses.asdict(self)
        return {k: v for k, v in values.items() if not (k in ADDED_LATER and v == ADDED_LATER[k])}

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> LearnerConfig:
        """Builds a config from a dict (lists become tuples), refusing unknown keys by name."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown LearnerConfig keys: {', '.join(unknown)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})
