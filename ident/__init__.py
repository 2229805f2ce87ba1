"""ptoid identification and analysis on signal tables (no file I/O)."""
