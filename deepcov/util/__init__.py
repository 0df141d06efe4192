"""The ground floor: strict settings models, strict JSON, devices, Ctrl-C handling, seeds.

Imports nothing of deepcov.
"""
