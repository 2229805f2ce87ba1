"""The memory budget (issue 13 item 2): one setting, ``--memory-budget`` or
``PTOID_MEMORY_BUDGET``, from which every reader's cap is derived; a file that would exceed a
cap is one line naming the file, what it would take and the budget; salvage reads what
fits."""

from __future__ import annotations

import os
import zlib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipelines.cli.main import main
from pipelines.recordings import budget
from pipelines.recordings.budget import MemoryBudget, MemoryBudgetError, parse_size
from pipelines.recordings.io.can.registry import read_frames

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic"
MIB, GIB = 1 << 20, 1 << 30


@pytest.mark.parametrize(("text", "n"), [
    ("2GiB", 2 * GIB), ("512MiB", 512 * MIB), ("1.5G", 3 * GIB // 2), ("2GB", 2 * 10**9),
    (" 768 mib ", 768 * MIB), (str(400 * MIB), 400 * MIB), ("1TiB", 1 << 40)])
def test_sizes(text: str, n: int) -> None:
    assert parse_size(text) == n


@pytest.mark.parametrize(("text", "message"), [
    ("lots", "expected a size such as 2GiB"), ("2 parsecs", "expected a size"),
    ("100MiB", "100MiB is below the 320 MiB"), ("-1G", "expected a size")])
def test_bad_sizes(text: str, message: str) -> None:
    with pytest.raises(MemoryBudgetError, match=message):
        parse_size(text)


def test_the_default_caps_are_the_documented_ones() -> None:
    """The table of the module docstring and the README, at the default 2 GiB."""
    b = MemoryBudget()
    assert b.total == 2 * GIB and b.container_bytes == 64 * MIB and b.chunk_bytes == 256 * MIB
    assert b.line_bytes == MIB and b.text_table_bytes == 224 * MIB
    assert b.frame_bytes == 448 * MIB and b.parquet_bytes == 448 * MIB
    assert b.grid_samples(3) == 11_184_810  # 3.1 h at 1 kHz
    from pipelines.recordings.io.mcap.reader import SAMPLE_BYTES

    assert b.frame_bytes // SAMPLE_BYTES == 3_914_683  # MCAP samples (the docstring's 3.9 M)
    assert b.fit_rows == 6_815_744  # rows a fit may take (1.9 h at 1 kHz)
    half = MemoryBudget(GIB)  # everything scales down with the budget
    assert half.container_bytes == 32 * MIB and half.chunk_bytes == 128 * MIB
    assert half.text_table_bytes == 96 * MIB and half.grid_samples(3) == 4_793_490


def test_the_environment_sets_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(budget.ENV, "1GiB")
    assert budget.current().total == GIB
    monkeypatch.setenv(budget.ENV, "a lot")
    with pytest.raises(MemoryBudgetError, match="PTOID_MEMORY_BUDGET: expected a size"):
        budget.current()


def _grid_table(tmp: Path, seconds: float) -> tuple[Path, Path]:
    """Three channels whose clock runs ``seconds`` s: a grid of seconds × 1000 samples."""
    t = [0.0, 0.001, 0.002, seconds]
    p = tmp / "long.csv"
    pd.DataFrame({"time [s]": t, "torque [N·m]": [1.0, 2, 3, 4], "speed_in [rad/s]": [50.0] * 4,
                  "speed_out [rad/s]": [50.0] * 4}).to_csv(p, index=False)
    m = tmp / "long.toml"
    m.write_text('[resample]\nrate_hz = 1000.0\nmax_gap_s = 1e9\n'
                 + "".join(f'[channels.{c}]\nsource = "{c} [{u}]"\nunit = "{u}"\n'
                           for c, u in (("torque", "N·m"), ("speed_in", "rad/s"),
                                        ("speed_out", "rad/s"))), encoding="utf-8")
    return p, m


def test_a_grid_beyond_the_budget_is_one_line(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    p, m = _grid_table(tmp_path, 5000.0)  # 5 M samples of 3 channels
    out = tmp_path / "o.parquet"
    before = os.environ.get(budget.ENV)
    assert main(["ingest", str(p), "--signals", str(m), "--out", str(out),
                 "--memory-budget", "1GiB"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"ptoid ingest: error: {p}: a grid of 5,000,001 samples of 3 channel(s) (5000 s at "
        "1000 Hz) would exceed the 4,793,490 samples allowed by the memory budget of 1 GiB "
        "(from --memory-budget 1GiB): lower [resample] rate_hz, or split the recording")
    assert not out.exists() and os.environ.get(budget.ENV) == before  # restored after main


def test_a_blf_container_beyond_the_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    """A container that holds exactly what it declares, 20 MiB: read under the default
    budget, refused before inflating under 512 MiB (16 MiB containers)."""
    from pipelines.recordings.io.can.blf import inflate

    raw = bytes(range(256)) * (20 * MIB // 256)
    payload = zlib.compress(raw, 1)
    assert inflate(payload, len(raw)) == raw
    monkeypatch.setenv(budget.ENV, "512MiB")
    with pytest.raises(zlib.error, match="more than the 16 MiB a log container may hold "
                                         "under the memory budget of 512 MiB"):
        inflate(payload, len(raw))


def test_frames_beyond_the_budget_error_or_salvage(monkeypatch: pytest.MonkeyPatch) -> None:
    from pipelines.recordings.io.can import _base

    rec = DATA / "freeplay-overrun.log"
    full, _ = read_frames(rec)
    # the cap itself is tested above; here what the reader does at it: 100 kB of frames,
    # read in blocks of 32 KiB of text
    monkeypatch.setattr(_base, "TEXT_BLOCK", 32 << 10)
    monkeypatch.setattr(MemoryBudget, "frame_bytes", property(lambda self: 100_000))
    with pytest.raises(MemoryBudgetError, match=r"freeplay-overrun.log: reading its frames "
                       r"whole \([\d,]+ so far\) would exceed the 97.7 KiB of frames allowed by "
                       r"the memory budget of 2 GiB \(default; raise it with --memory-budget"):
        read_frames(rec)
    part, rep = read_frames(rec, salvage=True)
    assert 0 < len(part) < len(full) and rep.frames == len(part)
    assert _base._nbytes(part) <= 100_000 < _base._nbytes(full)  # the columns' bytes
    np.testing.assert_array_equal(part.timestamp, full.timestamp[:len(part)])
    np.testing.assert_array_equal(part.data, full.data[:len(part)])
    assert f"reading stopped after {len(part):,} frames" in rep.damage


def test_a_parquet_table_beyond_the_budget(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    n = 200_000
    t = np.arange(n) / 1000.0
    p = tmp_path / "t.parquet"
    pd.DataFrame({"time": t, "torque [N·m]": np.sin(t) * 300}).to_parquet(p)
    assert main(["fatigue", str(p)]) == 0
    capsys.readouterr()
    monkeypatch.setattr(MemoryBudget, "parquet_bytes", property(lambda self: MIB))
    assert main(["fatigue", str(p)]) == 2
    err = capsys.readouterr().err
    import pyarrow.parquet as pq

    meta = pq.ParquetFile(p).metadata  # pyarrow's own account of the decompressed columns
    size = sum(meta.row_group(i).total_byte_size for i in range(meta.num_row_groups))
    assert 3.2e6 < size < 4e6  # two float64 columns of 200 000 rows, and the index
    assert f"{p}: its columns, {budget.format_size(size)} once decompressed (200,000 rows), " \
        "would exceed the " \
        "1 MiB of table allowed by the memory budget of 2 GiB" in err


def test_csv_text_beyond_the_budget(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    n = 50_000
    t = np.arange(n) / 1000.0
    p = tmp_path / "t.csv"
    pd.DataFrame({"time [s]": t, "torque [N·m]": np.sin(t) * 300}).to_csv(p, index=False)
    monkeypatch.setattr(MemoryBudget, "text_table_bytes", property(lambda self: 100_000))
    assert main(["fatigue", str(p)]) == 2
    assert f"{p}: its CSV text (decompressed; pandas needs about 7x the text in memory) " \
        "would exceed the 97.7 KiB of text allowed by the memory budget of 2 GiB" in \
        capsys.readouterr().err


def test_batch_workers_inherit_the_budget_and_retry_a_refusal(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--memory-budget reaches a batch's pool worker (through the environment); a refusal is
    the recording's error in the summary, marked for the next run to retry."""
    p, m = _grid_table(tmp_path, 1000.0)  # 1 M samples of 3 channels
    m.rename(tmp_path / "long.csv.signals.toml")
    out = tmp_path / "out"
    assert main(["batch", str(p), "--out", str(out), "--model", "linear", "--workers", "1",
                 "--job", "internal", "--memory-budget", "400MiB"]) == 1
    capsys.readouterr()
    err = pd.read_csv(out / "summary.csv").set_index("name").loc["long.csv", "error"]
    assert "a grid of 1,000,001 samples of 3 channel(s)" in err
    assert "would exceed the 898,779 samples allowed by the memory budget of 400 MiB (from " \
        "--memory-budget 400MiB)" in err
    import json

    doc = json.loads((out / "_batch" / "errors" / "long.csv.json").read_text())
    assert doc["transient"] is True and doc["error_type"] == "MemoryBudgetError"
    assert doc["pid"] != os.getpid()  # analysed in the worker, which had the budget


def test_mcap_samples_beyond_the_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    """Chunks each under their cap can still hold more samples than the budget: counted
    while read (every 4096 messages)."""
    from pipelines.recordings.io.mcap import reader
    from pipelines.recordings.io.mcap.reader import read_mcap

    rec = DATA / "linear.mcap"
    src = ["/rig/torque.value"]
    sig, _ = read_mcap(rec, src)
    n = len(sig[src[0]].value)
    monkeypatch.setattr(reader, "BUDGET_EVERY", 64)
    # room for a third of the samples
    monkeypatch.setattr(MemoryBudget, "frame_bytes",
                        property(lambda self: n // 3 * reader.SAMPLE_BYTES))
    with pytest.raises(MemoryBudgetError, match=r"linear.mcap: its decoded samples \([\d,]+ "
                       r"so far, about 120 bytes each while read\) would exceed the"):
        read_mcap(rec, src)


def test_a_fit_beyond_the_budget_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    """The fit's rows are capped too (about 181 B per row measured on ptoid fit); the
    3 000-row record fits at the default and is refused, before fitting, at 384.5 MiB."""
    rec = str(Path(__file__).resolve().parents[2] / "data" / "synthetic" / "backlash.blf")
    assert MemoryBudget(int(384.5 * MIB)).fit_rows == 2048
    assert main(["fit", rec, "--memory-budget", "384.5MiB"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"ptoid fit: error: {rec}: fitting 2,999 rows would exceed the 2,048 rows allowed by "
        "the memory budget of 384.5 MiB (from --memory-budget 384.5MiB): fit a shorter span "
        "or at a lower [resample] rate_hz, or raise the budget")
