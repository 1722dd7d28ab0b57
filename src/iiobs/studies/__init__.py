"""Studies built on runs: comparing estimators across arms and realism, tuning them, scoring
them on logs, and sweeps of runs over grids."""
