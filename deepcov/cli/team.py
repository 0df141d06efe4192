"""Moved to ``deepcov.worlds.team`` (teams as the commands see them); the old names are kept here."""

from deepcov.worlds.team import compare, evaluate, is_team_cases, render, team_policy  # noqa: F401
