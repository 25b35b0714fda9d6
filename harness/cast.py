"""Every entrant the harness runs or shows - learners, ablations, peers and references - named once: id, label,
colour, role, what it is, and what builds it (a learner's wiring of the core, or a factory's entry point).

A new entrant is one line in :data:`ENTRANTS`, like a BenchMARL registry entry. Pure data: both wings import it,
and it imports nothing of theirs (the learners' :class:`~algorithms.config.Wiring` is torch-free). An id not listed
here (an outside learner's results) is shown under its own id, in grey, or under the label it gave itself
(:func:`show_as`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from algorithms.config import Wiring


@dataclass(frozen=True)
class Entrant:
    """How one entrant is named, drawn and built."""

    id: str
    label: str
    colour: str
    """Okabe-Ito palette (readable in colour-blind vision too)."""
    role: str
    """'paper' (the paper's four learners), 'ablation', 'peer' (off-the-shelf learners: peers/) or 'reference'
    (fixed policies: the ceiling and the floor)."""
    description: str
    wiring: Wiring | None = None
    """A learner's wiring of the one core (:func:`algorithms.make_learner` builds it); None for the others."""
    entry_point: str | None = None
    """What builds a peer or a reference: ``package.module:factory``, called as ``factory(env, config, seed)``
    (``harness.run.agents.load_factory``); None for the learners."""


SCRIPTED, RANDOM = "scripted_ik", "random"
PEER_NOTE = "its defaults but our width and update schedule (pip install -e .[peers])"
ENTRANTS: dict[str, Entrant] = {
    e.id: e
    for e in (
        Entrant(
            "ddpg",
            "DDPG",
            "#E69F00",
            "paper",
            "six independent per-joint DDPG learners, each critic on its own obs and action",
            Wiring(multi_agent=True, centralized_critic=False),
        ),
        Entrant(
            "ddpg_single",
            "DDPG-Single",
            "#56B4E9",
            "paper",
            "one DDPG agent driving all six joints from the global observation",
            Wiring(multi_agent=False, centralized_critic=False),
        ),
        Entrant(
            "maddpg",
            "MADDPG",
            "#009E73",
            "paper",
            "six per-joint actors, centralized critics Q_i(s, a_1..a_6), uniform replay",
            Wiring(multi_agent=True, centralized_critic=True),
        ),
        Entrant(
            "cd_maddpg",
            "CD-MADDPG",
            "#D55E00",
            "paper",
            "MADDPG with curiosity-driven prioritized replay (CD-PER)",
            Wiring(multi_agent=True, centralized_critic=True, priority="curiosity"),
        ),
        Entrant(
            "maddpg_td_per",
            "MADDPG + TD-PER",
            "#CC79A7",
            "ablation",
            "ablation: MADDPG with TD-error prioritized replay",
            Wiring(multi_agent=True, centralized_critic=True, priority="td"),
        ),
        Entrant(
            "ddpg_single_cd_per",
            "DDPG-Single + CD-PER",
            "#0072B2",
            "ablation",
            "ablation: the single agent with CD-PER",
            Wiring(multi_agent=False, centralized_critic=False, priority="curiosity"),
        ),
        Entrant(
            "sb3_ddpg", "SB3 DDPG", "#8C564B", "peer", f"stable-baselines3 DDPG, {PEER_NOTE}", entry_point="peers.sb3:sb3_ddpg"
        ),
        Entrant("sb3_td3", "SB3 TD3", "#BCBD22", "peer", f"stable-baselines3 TD3, {PEER_NOTE}", entry_point="peers.sb3:sb3_td3"),
        Entrant(
            SCRIPTED,
            "scripted IK",
            "#000000",
            "reference",
            "damped-least-squares reference controller (the ceiling)",
            entry_point="harness.run.agents:scripted_ik",
        ),
        Entrant(
            RANDOM,
            "random",
            "#999999",
            "reference",
            "uniform random actions (the floor)",
            entry_point="harness.run.agents:random_policy",
        ),
    )
}
PAPER_ALGORITHMS = tuple(e.id for e in ENTRANTS.values() if e.role == "paper")
ABLATIONS = tuple(e.id for e in ENTRANTS.values() if e.role == "ablation")
PEERS = tuple(e.id for e in ENTRANTS.values() if e.role == "peer")
REFERENCES = tuple(e.id for e in ENTRANTS.values() if e.role == "reference")
LEARNERS = tuple(e.id for e in ENTRANTS.values() if e.wiring is not None)
PEER_ENTRY_POINTS = {e.id: e.entry_point for e in ENTRANTS.values() if e.role == "peer"}
"""How the harness builds each peer: as an outside learner (``harness.run.agents.load_factory``)."""
UNKNOWN_COLOUR = "#555555"


def is_entry_point(algo: str) -> bool:
    """Whether ``algo`` names an outside learner (``package.module:factory``) rather than a registered id."""
    return ":" in algo


def entrant_id(algo: str) -> str:
    """The name a trial is stored and shown under: a registered id itself, an entry point's factory name."""
    return algo.rsplit(":", 1)[1] if is_entry_point(algo) else algo


def wiring(algo: str) -> Wiring:
    """A learner's wiring of the core; a ValueError naming the learners for any other id."""
    entrant = ENTRANTS.get(algo)
    if entrant is None or entrant.wiring is None:
        raise ValueError(f"unknown learner {algo!r}; known: {', '.join(LEARNERS)}")
    return entrant.wiring


OUTSIDE_LABELS: dict[str, str] = {}
"""Display labels that outside learners gave themselves (a ``label`` on the agent, kept in ``meta.json``), as the
store's readers met them (:func:`show_as`)."""
LABEL = re.compile(r"[A-Za-z0-9][\w .,+()-]{0,39}")
"""What a label may be: up to 40 letters, digits, spaces and ``_.,+()-``: text to show in a table or legend, never
Markdown, a path or code."""


def check_label(algo: str, text: object) -> None:
    """A ValueError unless ``text`` may label the outside learner ``algo``: a :data:`LABEL`, not for a built-in
    entrant's id, and not a label another entrant has (a cast label or another outside learner's: two legend lines of
    one name), nor a second label for the same id."""
    if not isinstance(text, str) or not LABEL.fullmatch(text):
        raise ValueError(f"{algo}: label {text!r} is not up to 40 letters, digits, spaces and _.,+()-")
    if algo in ENTRANTS:
        raise ValueError(f"{algo}: a built-in entrant keeps its own label ({ENTRANTS[algo].label!r})")
    taken = {e.label.casefold(): e.id for e in ENTRANTS.values()} | {t.casefold(): a for a, t in OUTSIDE_LABELS.items()}
    if taken.get(text.casefold(), algo) != algo:
        raise ValueError(f"{algo}: label {text!r} is {taken[text.casefold()]}'s: an entrant's label is its own")
    if OUTSIDE_LABELS.get(algo, text) != text:
        raise ValueError(f"{algo}: labelled both {OUTSIDE_LABELS[algo]!r} and {text!r}")


def show_as(algo: str, text: str) -> None:
    """Shows the outside learner ``algo`` as ``text`` from now on (:func:`check_label` first)."""
    check_label(algo, text)
    OUTSIDE_LABELS[algo] = text


def label(algo: str) -> str:
    """The display name of an entrant; an unlisted id is its own label unless it gave itself one (:func:`show_as`)."""
    return ENTRANTS[algo].label if algo in ENTRANTS else OUTSIDE_LABELS.get(algo, algo)


def colour(algo: str) -> str:
    return ENTRANTS[algo].colour if algo in ENTRANTS else UNKNOWN_COLOUR
