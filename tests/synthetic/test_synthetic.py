"""Synthetic recordings: sensor models, every writer read back independently, sidecars,
bit-for-bit regeneration of data/synthetic."""

from __future__ import annotations

import json
import math
import tomllib
from collections import defaultdict
from pathlib import Path

import can
import cantools
import numpy as np
import pandas as pd
import pytest

from pipelines.config import load_config
from pipelines.synthetic import SensorSpec, make_recording, write_recording
from pipelines.synthetic.dataset import CASES, write_case
from pipelines.synthetic.encode import encode_frames
from pipelines.synthetic.recording import DEFAULT_DBC, START_TIME
from pipelines.synthetic.sensors import add_noise, quantise, rng_for, sample_times

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic"
START_S = START_TIME.timestamp()


@pytest.fixture(scope="module")
def db():
    return cantools.database.load_file(str(DEFAULT_DBC))


@pytest.fixture(scope="module")
def rec():
    return make_recording(load_config("table1-540"), 2.0, seed=7)


# -- sensor models ------------------------------------------------------------------------------
def test_quantisation_step_and_saturation():
    x = np.linspace(-3, 3, 10001)
    q = quantise(x, 0.125)
    assert np.all(np.abs(q - x) <= 0.0625 + 1e-12)  # half a step
    assert np.allclose(np.round(q / 0.125), q / 0.125)  # on the grid
    assert set(np.round(np.diff(np.unique(q)), 12)) == {0.125}
    sat = quantise(np.array([-10.0, 0.3, 10.0]), 0.1, 0.0, -1.0, 1.0)
    assert sat[0] == pytest.approx(-1.0) and sat[2] == pytest.approx(1.0)
    off = quantise(np.array([-124.6]), 1.0, -125.0)  # offset: raw = round(value - offset)
    assert off[0] == -125.0 + round(0.4)


def test_noise_level_and_seed_reproducibility():
    z = np.zeros(200_000)
    a = add_noise(z, 2.0, rng_for(1, "noise:x"))
    # standard error of a standard deviation from 2e5 samples is 2/sqrt(4e5) = 0.003: 5 sigma
    assert abs(a.std() - 2.0) < 0.016 and abs(a.mean()) < 0.025
    assert np.array_equal(a, add_noise(z, 2.0, rng_for(1, "noise:x")))
    assert not np.array_equal(a, add_noise(z, 2.0, rng_for(2, "noise:x")))
    assert not np.array_equal(a, add_noise(z, 2.0, rng_for(1, "noise:y")))
    assert np.array_equal(add_noise(z[:10], 0.0, rng_for(1, "k")), z[:10])


def test_rates_jitter_bounds_and_dropped_share():
    st = sample_times(10.0, 1000.0, rng_for(3, "bus"), jitter_s=200e-6, drop=0.01)
    assert st.sent == 10_000
    d = st.time_ns - st.nominal_ns
    assert d.min() >= 0 and d.max() < 200_000 and np.all(d % 1000 == 0)  # whole µs
    assert d.max() > 150_000  # the bound is used (U[0, 200 µs))
    assert np.all(np.diff(st.time_ns) > 0)  # jitter < half a period: order kept
    # binomial(10000, 0.01): mean 100, sd 10; 5 sd
    assert abs(st.dropped - 100) < 50
    assert np.array_equal(st.nominal_ns, st.index * 1_000_000)
    clean = sample_times(1.0, 100.0, rng_for(3, "bus"))
    assert clean.sent == 100 and clean.dropped == 0
    assert np.array_equal(clean.time_ns, np.arange(100) * 10_000_000)
    with pytest.raises(ValueError, match="jitter_s"):
        SensorSpec(jitter_s=0.001)
    with pytest.raises(ValueError, match="drop"):
        SensorSpec(drop=1.0)
    with pytest.raises(ValueError, match="unknown quantities"):
        SensorSpec(noise={"torqe": 1.0})


def test_recording_rates_and_drops(rec):
    counts = {s.name: (len(s), s.times.sent) for s in rec.can}
    assert counts["PtoTorque"][1] == 2000 and counts["PtoSpeed"][1] == 2000
    assert counts["EEC1"][1] == 200 and counts["RearPTO"][1] == 200
    assert counts["PTO"][1] == 20  # the DBC's cycle time, 100 ms
    assert counts["RigStatus"][1] == 60  # three pages, 100 ms each
    dropped = sum(s.times.dropped for s in rec.can)
    sent = sum(s.times.sent for s in rec.can)
    assert dropped / sent < 0.01  # drop 0.001


def test_sensor_values_follow_the_simulation(rec):
    """Values = truth + noise, quantised: residual within 5 sigma + half a step."""
    spec = rec.sensors
    for st in rec.can:
        for q, v in st.values.items():
            sigma = spec.sigma(q) / (math.pi / 30 if st.units[q] == "rpm" else
                                     math.pi / 180 if st.units[q] == "deg" else 1.0)
            err = v - st.truth[q]
            if q.startswith("angle"):
                err = (err + 180.0) % 360.0 - 180.0
            assert np.max(np.abs(err)) <= 5 * sigma + st.steps[q] / 2 + 1e-9, (st.name, q)
            assert abs(np.std(err) - math.hypot(sigma, st.steps[q] / math.sqrt(12))) \
                < 0.2 * sigma + 1e-9, (st.name, q)
    eng = rec.stream("EEC1")
    n_e = rec.config.driveline.inertias[0].ratio
    assert np.median(eng.truth["engine_speed"]) == pytest.approx(540.0 * n_e, rel=2e-3)


# -- encoding -----------------------------------------------------------------------------------
def test_vectorised_encoding_matches_cantools(db):
    rng = np.random.default_rng(11)
    for m in db.messages:
        if m.is_multiplexed():
            continue
        n = 200
        values = {}
        for s in m.signals:
            lo = s.minimum if s.minimum is not None else 0
            hi = s.maximum if s.maximum is not None else 2 ** min(s.length, 16) - 1
            values[s.name] = quantise(rng.uniform(lo, hi, n), s.scale, s.offset, lo, hi)
        data = encode_frames(m, values, n)
        for i in range(n):
            ref = m.encode({k: float(v[i]) for k, v in values.items()}, strict=False,
                           padding=True)  # unused bits 1, as J1939 sends them
            assert bytes(data[i]) == ref, (m.name, i)
        # a signal not given is sent as all ones ("not available")
        first = m.signals[0]
        partial = encode_frames(m, {first.name: values[first.name]}, n)
        for i in range(5):
            dec = m.decode(bytes(partial[i]), decode_choices=False, scaling=False)
            assert m.decode(bytes(partial[i]), decode_choices=False)[first.name] == \
                pytest.approx(values[first.name][i])
            for s in m.signals[1:]:
                assert dec[s.name] == (-1 if s.is_signed else 2**s.length - 1), s.name


# -- writers: read back with python-can / mcap, decode with cantools ----------------------------
def _decode_can(path: Path, db) -> tuple[dict, list]:
    out: dict[str, list] = defaultdict(list)
    unknown = []
    for msg in can.LogReader(str(path)):
        try:
            m = db.get_message_by_frame_id(msg.arbitration_id)
        except KeyError:
            # J1939: match by PGN when the source address differs from the DBC's
            m = next((x for x in db.messages if x.is_extended_frame and msg.is_extended_id
                      and (x.frame_id >> 8) & 0x3FFFF == (msg.arbitration_id >> 8) & 0x3FFFF),
                     None)
            if m is None:
                unknown.append(msg.arbitration_id)
                continue
        out[m.name].append((msg.timestamp, m.decode(msg.data, decode_choices=False)))
    return out, unknown


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log"])
def test_can_writers_read_back(tmp_path, rec, db, suffix):
    path = tmp_path / f"run{suffix}"
    written = write_recording(rec, path)
    assert [p.name for p in written] == [f"run{suffix}", f"run{suffix}.truth.json",
                                         f"run{suffix}.signals.toml"]
    decoded, unknown = _decode_can(path, db)
    start = START_S if suffix != ".asc" else 0.0  # python-can ASC: relative to the start
    for st in rec.can:
        if st.frame_id not in {m.frame_id for m in db.messages}:
            continue
        got = decoded[st.name]
        assert len(got) == len(st), st.name
        t = np.array([g[0] for g in got]) - start
        # µs in the files; BLF: float epoch seconds (2.4e-7 s resolution) and truncation to ns
        assert np.max(np.abs(t - st.times.time_ns * 1e-9)) < 1.5e-6, st.name
        for q, sig in st.signals.items():
            v = np.array([g[1][sig] for g in got])
            np.testing.assert_allclose(v, st.values[q], atol=1e-9, err_msg=f"{st.name}.{sig}")
    n_background = sum(len(s) for s in rec.can if s.name.startswith("0x"))
    assert len(unknown) == n_background > 0
    # the first frame is within a period of the fixed start time, header included
    if suffix == ".blf":
        r = can.BLFReader(str(path))
        assert r.start_timestamp == pytest.approx(START_S)
    if suffix == ".asc":
        head = path.read_text().splitlines()[:5]
        assert head[0] == "date Mon Jun 01 08:00:00.000 2026"
        assert head[3] == "Begin Triggerblock Mon Jun 01 08:00:00.000 2026"


def test_mcap_writer_reads_back(tmp_path, rec):
    from mcap.reader import make_reader

    path = tmp_path / "run.mcap"
    write_recording(rec, path)
    tele = rec.stream("telemetry")
    topics: dict[str, list] = defaultdict(list)
    with path.open("rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            assert schema is not None and schema.encoding == "jsonschema"
            assert channel.message_encoding == "json"
            assert message.log_time == message.publish_time
            topics[channel.topic].append((message.log_time, json.loads(message.data)))
    n = len(tele)
    for q in ("torque", "speed_in", "speed_out", "angle_in", "angle_out", "load_torque"):
        msgs = topics[f"/rig/{q}"]
        assert len(msgs) == n
        t = np.array([m[0] for m in msgs]) - rec.start_ns
        assert np.array_equal(t, tele.times.time_ns)
        stamp = np.array([m[1]["stamp"]["sec"] * 10**9 + m[1]["stamp"]["nanosec"]
                          for m in msgs]) - rec.start_ns
        assert np.array_equal(stamp, t)
        v = np.array([m[1]["value"] for m in msgs])
        # values rounded to 3 digits below the step in JSON
        np.testing.assert_allclose(v, tele.values[q], atol=tele.steps[q] * 1e-3)
        err = v - tele.truth[q]
        assert np.max(np.abs(err)) <= 5 * rec.sensors.sigma(q) + tele.steps[q]
    blocks = topics["/rig/telemetry"]
    assert len(blocks) == math.ceil(n / rec.sensors.block_size)
    bt = np.concatenate([b[1]["time_ns"] for b in blocks]) - rec.start_ns
    assert np.array_equal(bt, tele.times.time_ns)
    np.testing.assert_allclose(np.concatenate([b[1]["torque"] for b in blocks]),
                               tele.values["torque"], atol=1e-3 * tele.steps["torque"])
    assert len(topics["/tractor/engine_speed"]) == len(rec.stream("engine"))
    assert len(topics["/tractor/pto_speed"]) == len(rec.stream("pto"))


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_table_writers(tmp_path, rec, suffix):
    path = tmp_path / f"run{suffix}"
    write_recording(rec, path)
    t = pd.read_parquet(path) if suffix == ".parquet" else pd.read_csv(path)
    assert list(t.columns) == ["time", "torque", "load_torque", "speed_in", "speed_out",
                               "angle_in", "angle_out", "engine_speed", "pto_speed"]
    assert len(t) == 2000 and np.allclose(np.diff(t["time"]), 1e-3)
    np.testing.assert_allclose(t["torque"], rec.table["torque"], rtol=1e-11)
    sim = rec.simulation
    truth = np.interp(t["time"], sim["time"], sim["torque"])
    assert np.max(np.abs(t["torque"] - truth)) < 5 * rec.sensors.sigma("torque") + 0.01


# -- sidecars -----------------------------------------------------------------------------------
def test_truth_sidecar_and_channel_map(tmp_path):
    cfg = load_config(Path(DATA / "configs" / "backlash.toml"))
    r = make_recording(cfg, 1.0, seed=3)
    write_recording(r, tmp_path / "b.blf")
    truth = json.loads((tmp_path / "b.blf.truth.json").read_text())
    assert truth["seed"] == 3 and truth["duration"] == 1.0
    assert truth["start_time"] == "2026-06-01T08:00:00Z"
    d = truth["driveline"]
    assert d["two_inertia"]["I1"] == pytest.approx(13.62944)
    assert d["two_inertia"]["I2"] == pytest.approx(34.0736)
    assert d["two_inertia"]["k"] == pytest.approx(4097.5609756)
    assert d["two_inertia"]["c"] == pytest.approx(40.0)
    assert d["two_inertia"]["natural_frequency_hz"] == pytest.approx(3.265, abs=1e-3)
    assert d["modal"]["natural_frequencies_hz"][0] == pytest.approx(3.265, abs=1e-3)
    assert d["shafts"][0]["elements"]["backlash"]["gap"] == pytest.approx(math.radians(1.5))
    assert d["engine_ratio"] == 3.52
    assert [e["type"] for e in truth["excitation"]] == ["Constant", "Harmonic"]
    assert truth["sensors"]["noise"]["torque"] == 2.0
    streams = {s["name"]: s for s in truth["streams"]}
    assert streams["EEC1"]["frame_id"] == 0x0CF00400
    assert streams["PtoTorque"]["frames"] + streams["PtoTorque"]["dropped"] == 1000
    text = (tmp_path / "b.blf.signals.toml").read_text()
    assert truth["signals_toml"] == text
    m = tomllib.loads(text)
    assert Path(m["dbc"][0]).name == "ptoid_synthetic.dbc"
    assert (tmp_path / m["dbc"][0]).resolve() == DEFAULT_DBC.resolve()
    assert m["channels"]["torque"] == {"source": "PtoTorque.ShaftTorque", "unit": "N.m"}
    assert m["channels"]["speed_in"] == {"source": "PtoSpeed.SpeedIn", "unit": "rpm",
                                         "ratio": 1.0}
    assert m["resample"]["rate_hz"] == 1000.0
    assert "# source = \"EEC1.EngSpeed\"" in text and "# ratio = 3.52" in text
    # overrun pitch infinity is a string in JSON
    r2 = make_recording(load_config(DATA / "configs" / "overrun.toml"), 0.2, seed=0)
    write_recording(r2, tmp_path / "o.mcap")
    t2 = json.loads((tmp_path / "o.mcap.truth.json").read_text())
    assert t2["driveline"]["shafts"][0]["elements"]["overrun"]["pitch"] == \
        pytest.approx(2 * math.pi / 24)
    mm = tomllib.loads((tmp_path / "o.mcap.signals.toml").read_text())
    assert mm["mcap"]["time_source"] == "publish_time"
    assert mm["channels"]["angle_out"] == {"source": "/rig/angle_out.value", "unit": "rad"}


# -- the committed set --------------------------------------------------------------------------
def test_committed_set_is_complete():
    files = sorted(p.name for p in DATA.iterdir() if p.is_file())
    suffixes = set()
    for case in CASES:
        assert (DATA / "configs" / f"{case.name}.toml").exists()
        for s in case.formats:
            suffixes.add(s)
            for name in (f"{case.name}{s}", f"{case.name}{s}.truth.json",
                         f"{case.name}{s}.signals.toml"):
                assert name in files
    assert suffixes == {".blf", ".asc", ".log", ".mcap"}
    assert sum((DATA / f).stat().st_size for f in files) < 6_000_000


@pytest.mark.parametrize("name", ["overrun", "hooke"])
def test_regenerated_bit_for_bit(tmp_path, name):
    """Recordings are compared byte for byte (the zstd chunks of MCAP are deterministic for a
    given zstandard build); the sidecars too, except the DBC path, relative to the folder."""
    case = next(c for c in CASES if c.name == name)
    for p in write_case(case, tmp_path):
        ref = DATA / p.name
        if p.suffix in (".json", ".toml"):
            a = p.read_text().replace(str(DEFAULT_DBC.resolve()), "../dbc/ptoid_synthetic.dbc")
            assert a == ref.read_text(), p.name
        else:
            assert p.read_bytes() == ref.read_bytes(), p.name


# -- CLI ------------------------------------------------------------------------------------------
def main(argv: list[str]) -> int:
    """``ptoid`` with only the sub-commands under test (independent of the others' imports)."""
    import argparse
    import sys

    from pipelines.cli import simulate, synth
    from sim.errors import PtoidError

    parser = argparse.ArgumentParser(prog="ptoid")
    sub = parser.add_subparsers(dest="command")
    simulate.register(sub)
    synth.register(sub)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except PtoidError as exc:
        print(f"ptoid {args.command}: error: {exc}", file=sys.stderr)
        return 2


def test_cli_simulate_recording_and_synth(tmp_path, capsys):
    out = tmp_path / "r.log"
    assert main(["simulate", "table1-540", "--duration", "0.5", "--out", str(out),
                 "--seed", "4", "--noise", "0", "--drop", "0"]) == 0
    assert "CAN frames" in capsys.readouterr().out
    assert (tmp_path / "r.log.truth.json").exists() and (tmp_path / "r.log.signals.toml").exists()
    truth = json.loads((tmp_path / "r.log.truth.json").read_text())
    assert truth["seed"] == 4 and truth["sensors"]["noise"]["torque"] == 0.0
    assert all(s["dropped"] == 0 for s in truth["streams"])
    tab = tmp_path / "t.parquet"
    assert main(["simulate", "table1-540", "--duration", "0.5", "--out", str(tab),
                 "--recording"]) == 0
    assert list(pd.read_parquet(tab).columns)[:2] == ["time", "torque"]
    assert main(["simulate", "table1-540", "--duration", "0.5", "--out", str(out),
                 "--jitter", "0.01"]) == 2
    assert "jitter" in capsys.readouterr().err
    assert main(["synth", str(tmp_path / "s"), "--case", "linear"]) == 0
    assert (tmp_path / "s" / "linear.blf").exists()
    assert main(["synth", str(tmp_path / "s"), "--case", "nope"]) == 2
