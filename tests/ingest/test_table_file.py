"""``write_parquet`` (pyarrow only, what ``ptoid ingest`` writes) gives the file
``DataFrame.to_parquet(index=False)`` gives: the same bytes, so the same table, dtypes,
NaN/null cells and ``attrs`` when read back."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipelines.recordings.ingest import ingest
from pipelines.recordings.table_file import write_parquet

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic"
RECORDINGS = sorted(p for p in DATA.iterdir() if p.name.endswith(".signals.toml"))


def _same_file(columns: dict[str, np.ndarray], attrs: dict[str, object], tmp_path: Path) -> None:
    ours, theirs = tmp_path / "ours.parquet", tmp_path / "pandas.parquet"
    write_parquet(columns, attrs, ours)
    df = pd.DataFrame(columns)
    df.attrs.update(attrs)
    df.to_parquet(theirs, index=False)
    assert ours.read_bytes() == theirs.read_bytes()
    back = pd.read_parquet(ours)
    pd.testing.assert_frame_equal(back, df)
    assert back.attrs == df.attrs


@pytest.mark.parametrize("smap", RECORDINGS[:3], ids=lambda p: p.name)
def test_ingested_table(smap: Path, tmp_path: Path) -> None:
    rec = DATA / smap.name.removesuffix(".signals.toml")
    res = ingest(rec, smap)
    assert list(res.columns) == list(res.table.columns)
    assert res.table.attrs == res.attrs
    _same_file(res.columns, res.attrs, tmp_path)


def test_nan_bool_int_and_no_attrs(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=1000)
    x[[3, 10, 500]] = np.nan
    cols = {"time": np.arange(1000) / 1e3, "x": x, "valid_x": np.isfinite(x),
            "n": np.arange(1000, dtype=np.int64), "y": x.astype(np.float32)}
    _same_file(cols, {"source": "a", "rate_hz": 1000.0, "start_time_utc": None}, tmp_path)
    _same_file(cols, {}, tmp_path)


def test_other_dtype_is_refused(tmp_path: Path) -> None:
    with pytest.raises(TypeError, match="not handled"):
        write_parquet({"s": np.array(["a", "b"])}, {}, tmp_path / "x.parquet")


def test_cli_ingest_writes_the_pandas_file_without_pandas(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    """With the DBC's plans cached, ``ptoid ingest`` of a BLF imports neither pandas nor
    numba nor cantools, and writes the file pandas writes."""
    monkeypatch.setenv("PTOID_CACHE_DIR", str(tmp_path / "cache"))
    rec = DATA / "backlash.blf"
    text = (DATA / "backlash.blf.signals.toml").read_text().replace(
        "../dbc/", str(DATA.parent / "dbc") + "/")
    smap = tmp_path / "m.signals.toml"
    smap.write_text(text)
    out = tmp_path / "o.parquet"
    from pipelines.cli.main import main

    assert main(["ingest", str(rec), "--signals", str(smap), "--out", str(out)]) == 0  # warm
    code = ("import sys\n"
            "from pipelines.cli.main import main\n"
            f"assert main(['ingest', {str(rec)!r}, '--signals', {str(smap)!r}, '--out', "
            f"{str(out)!r}]) == 0\n"
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'pandas', 'numba', "
            "'cantools', 'can', 'asammdf', 'scipy'}))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "[]"
    ref = tmp_path / "ref.parquet"
    ingest(rec, smap).table.to_parquet(ref, index=False)
    assert out.read_bytes() == ref.read_bytes()
