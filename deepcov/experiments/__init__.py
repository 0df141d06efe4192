"""Above the learners: one training entry point, comparisons, sweeps, statistics over seeds, benchmarks."""
