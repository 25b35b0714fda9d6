"""Every entrant the harness runs or shows - learners, ablations and references - named once: id, label, colour, role.

A new entrant is one line in :data:`ENTRANTS` (a learner also needs its entry in :mod:`algorithms.registry`).
Pure data: both wings import it, and it imports nothing of theirs. An id not listed here (an outside learner's
results) is shown under its own id, in grey, or under the label it gave itself (:func:`show_as`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass


@dataclass(frozen=True)
class Entrant:
    """How one entrant is named and drawn."""

    id: str
    label: str
    colour: str
    """Okabe-Ito palette (readable in colour-blind vision too)."""
    role: str
    """'paper' (the paper's four learners), 'ablation', 'peer' (off-the-shelf learners: peers/) or 'reference'
    (fixed policies: the ceiling and the floor)."""


SCRIPTED, RANDOM = "scripted_ik", "random"
ENTRANTS: dict[str, Entrant] = {
    e.id: e
    for e in (
        Entrant("ddpg", "DDPG", "#E69F00", "paper"),
        Entrant("ddpg_single", "DDPG-Single", "#56B4E9", "paper"),
        Entrant("maddpg", "MADDPG", "#009E73", "paper"),
        Entrant("cd_maddpg", "CD-MADDPG", "#D55E00", "paper"),
        Entrant("maddpg_td_per", "MADDPG + TD-PER", "#CC79A7", "ablation"),
        Entrant("ddpg_single_cd_per", "DDPG-Single + CD-PER", "#0072B2", "ablation"),
        Entrant("sb3_ddpg", "SB3 DDPG", "#8C564B", "peer"),
        Entrant("sb3_td3", "SB3 TD3", "#BCBD22", "peer"),
        Entrant(SCRIPTED, "scripted IK", "#000000", "reference"),
        Entrant(RANDOM, "random", "#999999", "reference"),
    )
}
PAPER_ALGORITHMS = tuple(e.id for e in ENTRANTS.values() if e.role == "paper")
ABLATIONS = tuple(e.id for e in ENTRANTS.values() if e.role == "ablation")
PEERS = tuple(e.id for e in ENTRANTS.values() if e.role == "peer")
REFERENCES = tuple(e.id for e in ENTRANTS.values() if e.role == "reference")
PEER_ENTRY_POINTS = {"sb3_ddpg": "peers.sb3:sb3_ddpg", "sb3_td3": "peers.sb3:sb3_td3"}
"""How the harness builds each peer: as an outside learner (``harness.run.agents.load_factory``)."""
DESCRIPTIONS = {
    SCRIPTED: "damped-least-squares reference controller (the ceiling)",
    RANDOM: "uniform random actions (the floor)",
    "sb3_ddpg": "stable-baselines3 DDPG, its defaults but our width and update schedule (pip install -e .[peers])",
    "sb3_td3": "stable-baselines3 TD3, its defaults but our width and update schedule (pip install -e .[peers])",
}
"""What each entrant outside the learner registry is (the registry describes its own)."""
UNKNOWN_COLOUR = "#555555"


OUTSIDE_LABELS: dict[str, str] = {}
"""Display labels that outside learners gave themselves (a ``label`` on the agent, kept in ``meta.json``), as the
store's readers met them (:func:`show_as`)."""
LABEL = re.compile(r"[A-Za-z0-9][\w .,+()-]{0,39}")
"""What a label may be: up to 40 letters, digits, spaces and ``_.,+()-``: text to show in a table or legend, never
Markdown, a path or code."""


def show_as(algo: str, text: str) -> None:
    """Shows the outside learner ``algo`` as ``text`` from now on; a ValueError for a text that is not a :data:`LABEL`,
    a built-in entrant's id, or a second label for the same id."""
    if not isinstance(text, str) or not LABEL.fullmatch(text):
        raise ValueError(f"{algo}: label {text!r} is not up to 40 letters, digits, spaces and _.,+()-")
    if algo in ENTRANTS:
        raise ValueError(f"{algo}: a built-in entrant keeps its own label ({ENTRANTS[algo].label!r})")
    if OUTSIDE_LABELS.setdefault(algo, text) != text:
        raise ValueError(f"{algo}: labelled both {OUTSIDE_LABELS[algo]!r} and {text!r}")


def label(algo: str) -> str:
    """The display name of an entrant; an unlisted id is its own label unless it gave itself one (:func:`show_as`)."""
    return ENTRANTS[algo].label if algo in ENTRANTS else OUTSIDE_LABELS.get(algo, algo)


def colour(algo: str) -> str:
    return ENTRANTS[algo].colour if algo in ENTRANTS else UNKNOWN_COLOUR
