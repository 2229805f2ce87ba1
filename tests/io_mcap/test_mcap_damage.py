"""Damaged MCAP files: cut short, bad CRC, no summary, flipped byte in a zstd chunk.

Without ``salvage`` every case raises a RecordingError naming the file and the damage; with
``salvage`` the readable messages come back unchanged (a prefix of the samples, or all but the
damaged chunk) and the report says what was lost and where.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import pytest

from pipelines.recordings.io.frames import RecordingError
from pipelines.recordings.io.mcap import mcap_contents, read_mcap
from pipelines.recordings.io.mcap_write import blocks, scalars, write_mcap_json

SRC = ["/rig/torque.samples", "/rig/speed.value"]


@pytest.fixture(params=["zstd", "none"])
def recording(request, tmp_path, samples):
    """A file of ~12 chunks (8 KiB each before compression) and its samples."""
    t, torque, speed = samples
    p = tmp_path / f"good_{request.param}.mcap"
    write_mcap_json(p, {"/rig/torque": blocks(t, {"samples": torque}, 100, timing="t_ns"),
                        "/rig/speed": scalars(t[::10], {"value": speed[::10]})},
                    compression=request.param, chunk_size=8192)
    return p, t, torque, request.param


def _damaged(p, tmp_path, data, name="bad.mcap"):
    q = tmp_path / name
    q.write_bytes(bytes(data))
    return q


def _is_subsequence(got_t, got_v, t, v):
    """Every sample read is one of the written ones, at its time."""
    idx = np.searchsorted(t, got_t)
    assert np.all(idx < t.size)
    np.testing.assert_array_equal(t[idx], got_t)
    np.testing.assert_array_equal(v[idx], got_v)


@pytest.mark.parametrize("fraction", [0.3, 0.77])
def test_cut_short(recording, tmp_path, fraction):
    p, t, torque, _ = recording
    data = p.read_bytes()
    q = _damaged(p, tmp_path, data[:int(len(data) * fraction)])
    with pytest.raises(RecordingError, match=rf"{q.name}: file cut short.*salvage=True reads"):
        read_mcap(q, SRC)
    sig, rep = read_mcap(q, SRC, salvage=True)
    s = sig["/rig/torque.samples"]
    assert 0 < len(s) < t.size
    np.testing.assert_array_equal(s.time, t[:len(s)])  # a prefix, unchanged
    np.testing.assert_array_equal(s.value, torque[:len(s)])
    assert rep.truncated_at is not None and rep.truncated_at < len(data) * fraction
    assert "cut short" in rep.damage
    assert rep.frames > 0


def test_cut_after_the_data_section_loses_nothing(recording, tmp_path):
    p, t, torque, _ = recording
    q = _damaged(p, tmp_path, p.read_bytes()[:-12])  # footer and magic gone
    sig, rep = read_mcap(q, SRC)
    np.testing.assert_array_equal(sig["/rig/torque.samples"].value, torque)
    assert "no footer" in rep.damage and "no message lost" in rep.damage


def _chunk_offsets(data: bytes) -> list[int]:
    """Byte offsets of the chunk records (opcode 0x06) by a linear walk."""
    out, pos = [], 8
    while pos + 9 <= len(data):
        op = data[pos]
        n = int.from_bytes(data[pos + 1:pos + 9], "little")
        if op == 0x06:
            out.append(pos)
        if op == 0x02:  # footer
            break
        pos += 9 + n
    return out


@pytest.mark.parametrize("summary", [True, False])
def test_flipped_byte_in_a_chunk(tmp_path, samples, summary):
    """zstd chunk → decompression error; uncompressed chunk → CRC mismatch (both always
    checked, also without a summary where mcap's own reader drops validate_crcs)."""
    t, torque, speed = samples
    cases: list[tuple[Literal["zstd", "none"], str]] = [
        ("zstd", "do not decompress|CRC mismatch"), ("none", "CRC mismatch")]
    for compression, what in cases:
        p = tmp_path / f"{compression}.mcap"
        write_mcap_json(p, {"/rig/torque": blocks(t, {"samples": torque}, 100, timing="t_ns"),
                            "/rig/speed": scalars(t[::10], {"value": speed[::10]})},
                        compression=compression, chunk_size=8192, summary=summary)
        data = bytearray(p.read_bytes())
        chunks = _chunk_offsets(bytes(data))
        assert len(chunks) >= 4
        at = chunks[2] + 200  # inside the third chunk's records
        data[at] ^= 0x5A
        q = _damaged(p, tmp_path, data)
        with pytest.raises(RecordingError, match=rf"{q.name}: chunk at byte {chunks[2]}.*"
                                                 rf"({what}).*salvage=True skips"):
            read_mcap(q, SRC)
        sig, rep = read_mcap(q, SRC, salvage=True)
        s = sig["/rig/torque.samples"]
        assert 0 < len(s) < t.size
        _is_subsequence(s.time, s.value, t, torque)
        assert rep.garbled and rep.garbled[0][0] == chunks[2]
        assert f"chunk at byte {chunks[2]}" in rep.damage
        assert "log time" in rep.damage  # the time range lost


def test_flipped_byte_in_the_summary(recording, tmp_path):
    """The summary CRC catches it; the data are read by linear scan, nothing lost."""
    p, t, torque, _ = recording
    data = bytearray(p.read_bytes())
    data[-60] ^= 0x01
    q = _damaged(p, tmp_path, data)
    sig, rep = read_mcap(q, SRC)
    np.testing.assert_array_equal(sig["/rig/torque.samples"].value, torque)
    assert "summary" in rep.damage and "no message lost" in rep.damage


def test_no_summary_is_legal_and_read_linearly(tmp_path, samples):
    t, torque, _ = samples
    p = tmp_path / "nosummary.mcap"
    write_mcap_json(p, {"/rig/torque": blocks(t, {"samples": torque}, 100)}, summary=False)
    sig, rep = read_mcap(p, ["/rig/torque.samples"])
    np.testing.assert_array_equal(sig["/rig/torque.samples"].value, torque)
    assert rep.damage == ""
    with pytest.raises(RecordingError, match="no topic for source '/x.v'.*/rig/torque"):
        read_mcap(p, ["/x.v"])


def test_undecodable_message(tmp_path):
    from mcap.writer import Writer

    p = tmp_path / "garbage.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        w.start()
        cid = w.register_channel("/s", "json", 0)
        for i, data in enumerate([b'{"v": 1}', b'{"v": 2', b'{"v": 3}']):
            w.add_message(cid, log_time=i, data=data, publish_time=i)
        w.finish()
    with pytest.raises(RecordingError, match=r"garbage\.mcap: /s message at log time 1 ns.*"
                                             "does not decode"):
        read_mcap(p, ["/s.v"])
    sig, rep = read_mcap(p, ["/s.v"], salvage=True)
    assert sig["/s.v"].value.tolist() == [1.0, 3.0]
    assert len(rep.garbled) == 1 and "log time 1" in rep.garbled[0][1]


def test_not_an_mcap_file(tmp_path):
    q = tmp_path / "x.mcap"
    q.write_bytes(b"not an mcap file at all")
    for salvage in (False, True):
        with pytest.raises(RecordingError, match=r"x\.mcap: not an MCAP file"):
            read_mcap(q, ["/a.b"], salvage=salvage)


def test_contents_of_a_damaged_file(recording, tmp_path):
    p, _t, _q, _c = recording
    data = p.read_bytes()
    q = _damaged(p, tmp_path, data[:len(data) // 2])
    df = mcap_contents(q)
    assert "/rig/torque.samples" in set(df.source)
    assert "cut short" in df.attrs["report"]["damage"]
