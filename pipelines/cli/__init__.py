"""The ``ptoid`` command line."""
