"""Regenerate Crolla (1978)'s Figs. 5, 8, 11 and 13 as PNG files.

Usage: ``python examples/crolla1978.py [--out docs/figures]`` (or ``make figures``).
"""

from __future__ import annotations

import argparse

from pipelines.plots.paper import crolla_figures


def main() -> None:
    """Write the figures and print their paths."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="docs/figures", help="output folder")
    args = ap.parse_args()
    for p in crolla_figures(args.out):
        print(p)


if __name__ == "__main__":
    main()
