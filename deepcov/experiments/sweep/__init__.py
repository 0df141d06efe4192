"""Multi-seed sweeps: the plan and summary (``plan``), Ray Tune (``tune``), scoring (``compare``), curves."""
