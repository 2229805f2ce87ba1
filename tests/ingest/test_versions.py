"""``installed_version`` agrees with :func:`importlib.metadata.version`."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

import pytest

from pipelines.recordings._versions import installed_version


@pytest.mark.parametrize("dist", ["pandas", "cantools", "numpy", "pyarrow", "python-can",
                                  "ptoid"])
def test_same_as_importlib_metadata(dist: str) -> None:
    assert installed_version(dist) == version(dist)


def test_missing_distribution() -> None:
    with pytest.raises(PackageNotFoundError):
        installed_version("no-such-distribution-ptoid")
