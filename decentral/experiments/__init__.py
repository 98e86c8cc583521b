"""Many episodes: scenarios, jobs, backends, sweeps, results folders, provenance."""
