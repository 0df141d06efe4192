"""deepcov: camera coverage planning with ray tracing and reinforcement learning."""

__version__ = "0.1.0"
