"""Moved to ``deepcov.worlds.space`` (the 3D world as the commands see it); the old names are kept here."""

from deepcov.worlds.space import (  # noqa: F401
    POLICY_CHOICES,
    compare,
    evaluate,
    format_table,
    inspect,
    is_3d_cases,
    learned_policies,
    load_cases,
    render,
)
