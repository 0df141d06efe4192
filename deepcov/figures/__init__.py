"""Figures of results: training curves, episodes and value maps, shape families, the notebooks' explorer."""
