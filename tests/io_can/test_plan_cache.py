"""The DBC plan cache: a DBC seen before decodes without cantools, exactly as cantools does.

Every test points ``PTOID_CACHE_DIR`` at its own directory.
"""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import cantools
import numpy as np
import pytest
from cantools.database.can import Database
from test_dbc_decode import NESTED_DBC, random_frames, reference

from pipelines.recordings.io.can import dbc as dbc_mod
from pipelines.recordings.io.can.dbc import CanDecoder, DbcError, plan_cache_dir

ROOT = Path(__file__).resolve().parents[2]
DBC = ROOT / "data" / "dbc" / "ptoid_synthetic.dbc"
CORPUS_DBC = ROOT / "tests" / "ident_corpus" / "corpus.dbc"


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("PTOID_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache" / "dbc"


def _no_cantools(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*_a: object, **_k: object) -> None:
        raise AssertionError("cantools was asked although the plans are cached")

    monkeypatch.setattr(dbc_mod, "load_database", refuse)


def _plans(dec: CanDecoder) -> list[object]:
    return [(s.name, s.plans) for s in dec._scopes]


def _assert_decodes_like_cantools(dec: CanDecoder, db: Database, ft: object) -> None:
    got = dec.decode(ft)  # type: ignore[arg-type]
    ref = reference(db, ft)  # type: ignore[arg-type]
    assert set(ref) <= set(got)
    for name, rows in ref.items():
        s = got[name]
        assert s.time.tolist() == [ft.timestamp[i] for i, _ in rows], name  # type: ignore[attr-defined]
        want = np.array([v for _, v in rows], float)
        np.testing.assert_allclose(s.value, want, rtol=1e-12, atol=0, equal_nan=True,
                                   err_msg=name)
    for name, s in got.items():
        assert len(s) == len(ref.get(name, [])), name


@pytest.mark.parametrize("path", [DBC, CORPUS_DBC], ids=lambda p: p.name)
def test_cached_plans_equal_and_decode_like_cantools(path: Path, cache: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    fresh = CanDecoder(path, j1939_ranges=False)  # a miss: cantools, then the entry
    assert len(list(cache.glob("*.json"))) == 1
    _no_cantools(monkeypatch)
    cached = CanDecoder(path, j1939_ranges=False)  # a hit
    assert _plans(cached) == _plans(fresh) and cached.sources_ == fresh.sources_
    db = cantools.database.load_file(path)
    assert isinstance(db, Database)
    rng = np.random.default_rng(5)
    ids = np.array([m.frame_id for m in db.messages])
    ext = np.array([m.is_extended_frame for m in db.messages])
    ft, pick = random_frames(ids, ext, 3000, rng)
    for m in db.messages:
        if m.is_multiplexed():
            ft.data[ids[pick] == m.frame_id, 0] %= 3  # defined pages (cantools raises)
    _assert_decodes_like_cantools(cached, db, ft)
    got, want = cached.decode(ft), fresh.decode(ft)
    for name in want:
        assert np.array_equal(got[name].value, want[name].value, equal_nan=True), name
        assert got[name].choices == want[name].choices and got[name].unit == want[name].unit


def test_nested_multiplexing_from_the_cache(tmp_path: Path, cache: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "nested.dbc"
    path.write_text(NESTED_DBC)
    db = cantools.database.load_file(path)
    assert isinstance(db, Database)
    CanDecoder(path)
    _no_cantools(monkeypatch)
    rng = np.random.default_rng(7)
    ft, _ = random_frames(np.array([512]), np.array([False]), 400, rng)
    ft.data[:, 0] = rng.integers(1, 3, len(ft))
    ft.data[:, 1] = rng.integers(3, 7, len(ft))
    _assert_decodes_like_cantools(CanDecoder(path), db, ft)


def test_key_is_the_content(tmp_path: Path, cache: Path) -> None:
    path = tmp_path / "a.dbc"
    path.write_bytes(DBC.read_bytes())
    a = CanDecoder(path)
    path.write_text(DBC.read_text().replace("ShaftTorque", "ShaftTorqueX"))
    b = CanDecoder(path)  # same name, new content: a new entry
    assert "PtoTorque.ShaftTorqueX" in b.signal_names()
    assert "PtoTorque.ShaftTorqueX" not in a.signal_names()
    assert len(list(cache.glob("*.json"))) == 2
    CanDecoder(path, strict=False)  # strict is part of the key
    assert len(list(cache.glob("*.json"))) == 3


def test_bad_entries_are_misses(cache: Path) -> None:
    CanDecoder(DBC)
    (entry,) = cache.glob("*.json")
    for junk in ("", "{not json", '{"format": 999, "messages": []}', '{"messages": [1]}',
                 "[]"):
        entry.write_text(junk)
        dec = CanDecoder(DBC)
        assert "PtoTorque.ShaftTorque" in dec.signal_names()
    assert '"format": 1' in entry.read_text()  # rewritten by the last miss


def test_errors_are_not_cached_and_keep_their_messages(tmp_path: Path, cache: Path) -> None:
    bad = tmp_path / "bad.dbc"
    bad.write_text("VERSION \"\"\nBO_ 1 M: 8 X\n SG_ S : 0|8@1+ (1,0) [0|0] \"\" Y\n BO_ oops")
    for _ in range(2):
        with pytest.raises(DbcError, match="bad.dbc: cantools cannot parse this DBC"):
            CanDecoder(bad)
    assert not cache.exists() or not list(cache.glob("*.json"))
    with pytest.raises(DbcError, match="DBC file not found"):
        CanDecoder(tmp_path / "missing.dbc")
    with pytest.raises(DbcError, match="DBC path is not a file"):
        CanDecoder(tmp_path)


def test_cache_off_and_unwritable(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PTOID_CACHE_DIR", "off")
    assert plan_cache_dir() is None
    assert "PtoTorque.ShaftTorque" in CanDecoder(DBC).signal_names()
    blocker = tmp_path / "file"
    blocker.write_text("x")  # the cache directory cannot be made below a file
    monkeypatch.setenv("PTOID_CACHE_DIR", str(blocker))
    assert "PtoTorque.ShaftTorque" in CanDecoder(DBC).signal_names()
    monkeypatch.delenv("PTOID_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert plan_cache_dir() == tmp_path / "xdg" / "ptoid" / "dbc"


def test_concurrent_writers_leave_one_whole_entry(cache: Path) -> None:
    errors: list[BaseException] = []

    def build() -> None:
        try:
            for _ in range(5):
                assert "PtoTorque.ShaftTorque" in CanDecoder(DBC).signal_names()
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=build) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert [p.suffix for p in cache.iterdir()] == [".json"]  # no temporary file left


def test_a_cached_dbc_is_decoded_without_importing_cantools(cache: Path) -> None:
    CanDecoder(DBC)
    code = ("import sys\n"
            "from pipelines.recordings.io.can.dbc import CanDecoder\n"
            f"d = CanDecoder({str(DBC)!r})\n"
            "assert 'PtoTorque.ShaftTorque' in d.signal_names()\n"
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'cantools', 'can', "
            "'pandas', 'asammdf'}))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
