"""Scoring policies on cases: episodes, summaries against the oracle, validation sets."""
