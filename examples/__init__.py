"""Entrants written only against the public learner contract (README, "A learner of your own")."""
