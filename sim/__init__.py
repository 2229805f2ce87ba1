"""ptoid simulation: the non-linear lumped driveline model (no file I/O)."""
