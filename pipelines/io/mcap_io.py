"""MCAP reading entry points (the implementation lives in :mod:`pipelines.io.mcap`)."""

from .mcap import JsonDecoderFactory, mcap_contents, read_mcap

__all__ = ["JsonDecoderFactory", "mcap_contents", "read_mcap"]
