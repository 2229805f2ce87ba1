"""A new user's first hour (issue 11 items 1 and 2): a channel map proposed from the
recording, every mistake of a map at once, units never guessed.

References: the committed sidecar maps of ``data/synthetic`` (written with the truth of
each recording): a proposed map must ingest to the same table; the recordings' truth for
the fit at the end of the chain.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipelines.cli.main import main
from pipelines.recordings.ingest import ingest

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "data" / "synthetic"
DBC = REPO / "data" / "dbc" / "ptoid_synthetic.dbc"


def _copy(name: str, tmp: Path) -> Path:
    dst = tmp / name
    shutil.copy(DATA / name, dst)
    return dst


@pytest.mark.parametrize("name", ["backlash.blf", "overrun.log", "slip.asc", "linear.mcap",
                                  "freeplay-overrun.mcap"])
def test_proposed_map_ingests_as_the_truths_map(name: str, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    rec = _copy(name, tmp_path)
    dbc = ["--dbc", str(DBC)] if rec.suffix in (".blf", ".log", ".asc") else []
    assert main(["init-signals", str(rec), *dbc]) == 0
    out = capsys.readouterr().out
    side = rec.with_name(rec.name + ".signals.toml")
    assert side.is_file() and f"wrote {side}" in out
    text = side.read_text(encoding="utf-8")
    assert "# alternatives:" in text or "# candidates:" in text
    if dbc:  # the DBC path is written relative to the map
        rel = Path(text.split('dbc = ["')[1].split('"')[0])
        assert not rel.is_absolute() and (side.parent / rel).resolve() == DBC.resolve()
    got = ingest(rec, side).table
    ref = ingest(DATA / name, DATA / f"{name}.signals.toml").table
    assert sorted(got.columns) == sorted(ref.columns)
    for c in got.columns:
        np.testing.assert_allclose(got[c].to_numpy(float), ref[c].to_numpy(float),
                                   rtol=0, atol=0, err_msg=c)


def test_new_user_chain_without_hand_edits(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    """init-signals RECORDING → ingest → fit → fatigue → report, nothing edited."""
    rec = _copy("backlash.blf", tmp_path)
    assert main(["init-signals", str(rec), "--dbc", str(DBC)]) == 0
    assert main(["ingest", str(rec), "--out", str(tmp_path / "t.parquet")]) == 0
    assert main(["fit", str(rec), "--json", str(tmp_path / "fit.json")]) == 0
    fit = json.loads((tmp_path / "fit.json").read_text())
    truth = json.loads((DATA / "backlash.blf.truth.json").read_text())
    k_true = truth["driveline"]["two_inertia"]["k"]
    assert fit["model"] == "backlash"
    assert fit["parameters"]["k"]["value"] == pytest.approx(k_true, rel=0.02)
    assert main(["fatigue", str(rec)]) == 0
    assert "hysteresis gate" in capsys.readouterr().out
    assert main(["report", str(rec), "--out", str(tmp_path / "rep")]) == 0
    assert (tmp_path / "rep" / "report.html").is_file()


def test_every_mistake_of_a_map_at_once(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    rec = _copy("backlash.blf", tmp_path)
    bad = tmp_path / "m.toml"
    bad.write_text(f'dbc = ["{DBC}"]\n'
                   '[channels.torque]\nsource = "PtoTorque.Torque"\nunit = "N·m"\n'
                   '[channels.speed_in]\nsource = "EEC1.EngineSpeed"\nunit = "rpm"\n'
                   '[channels.speed_out]\nsource = "RearPTO.Speed"\nunit = "rpm"\n')
    assert main(["ingest", str(rec), "--signals", str(bad), "--out",
                 str(tmp_path / "t.parquet")]) == 2
    err = capsys.readouterr().err
    assert "3 sources are not in the DBC" in err
    for wrong, right in (("'Torque'", "PtoTorque.ShaftTorque"), ("'EngineSpeed'", "EEC1.EngSpeed"),
                         ("'Speed'", "RearPTO.RearPTOSpeed")):
        assert wrong in err and right in err
    # the map's own mistakes: all of them in one message, each with its suggestion
    bad.write_text('dbc = ["x.dbc"]\n[channels.torqe]\nsource = "A.B"\n'
                   '[channels.speed_in]\nsource = "C.D"\nunit = "rpn"\n'
                   '[channels.speed_out]\nsourse = "E.F"\n')
    assert main(["ingest", str(rec), "--signals", str(bad), "--out",
                 str(tmp_path / "t.parquet")]) == 2
    err = capsys.readouterr().err
    assert "3 problems" in err and "did you mean 'torque'" in err
    assert "unit 'rpn' is not known" in err and "did you mean 'source'" in err
    # a DBC that is not there: where it looked
    bad.write_text('dbc = ["nowhere.dbc"]\n[channels.torque]\nsource = "A.B"\nunit = "N·m"\n')
    assert main(["ingest", str(rec), "--signals", str(bad), "--out",
                 str(tmp_path / "t.parquet")]) == 2
    err = capsys.readouterr().err
    assert f"looked in {tmp_path.resolve()}" in err and "relative to the map's folder" in err


def test_template_names_the_shipped_dbc(tmp_path: Path) -> None:
    out = tmp_path / "signals.toml"
    assert main(["init-signals", "--out", str(out)]) == 0
    text = out.read_text(encoding="utf-8")
    from pipelines.recordings.io.can.dbc import CanDecoder

    names = set(CanDecoder([str(DBC)]).signal_names())
    for src in ("PtoTorque.ShaftTorque", "EEC1.EngSpeed", "RearPTO.RearPTOSpeed"):
        assert f'source = "{src}"' in text and src in names


def _rpm_csv(tmp_path: Path, header: dict[str, str]) -> Path:
    t = ingest(DATA / "linear.blf", DATA / "linear.blf.signals.toml").table.dropna()
    rpm = 30.0 / np.pi
    df = pd.DataFrame({header["time"]: t["time"], header["torque"]: t["torque"],
                       header["speed_in"]: t["speed_in"] * rpm,
                       header["speed_out"]: t["speed_out"] * rpm})
    p = tmp_path / "mine.csv"
    df.to_csv(p, index=False)
    return p


def test_an_rpm_csv_without_units_is_refused(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    p = _rpm_csv(tmp_path, {c: c for c in ("time", "torque", "speed_in", "speed_out")})
    assert main(["fit", str(p), "--model", "linear"]) == 2
    err = capsys.readouterr().err
    assert "mine.csv" in err and "no unit for column(s) torque, speed_in, speed_out" in err
    assert "columns found: time, torque, speed_in, speed_out" in err
    assert "never guesses units" in err and "Traceback" not in err


def test_an_rpm_csv_with_units_fits_the_truth(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    p = _rpm_csv(tmp_path, {"time": "time [s]", "torque": "torque [N·m]",
                            "speed_in": "speed_in [rpm]", "speed_out": "speed_out [rpm]"})
    j = tmp_path / "fit.json"
    assert main(["fit", str(p), "--model", "linear", "--json", str(j)]) == 0
    k = json.loads(j.read_text())["parameters"]["k"]["value"]
    assert k == pytest.approx(4097.56, rel=0.02)  # the run gave 429


def test_values_that_do_not_fit_their_unit_are_warned(tmp_path: Path,
                                                      caplog: pytest.LogCaptureFixture
                                                      ) -> None:
    # rpm values declared as rad/s: p.t.o. speeds of ~540 "rad/s"
    p = _rpm_csv(tmp_path, {"time": "time", "torque": "torque [N·m]",
                            "speed_in": "speed_in [rad/s]", "speed_out": "speed_out [rad/s]"})
    from pipelines.recordings.ingest import read_signal_table

    with caplog.at_level("WARNING", logger="ptoid"):
        df = read_signal_table(p)
    warns = df.attrs["warnings"]
    assert len(warns) == 2 and all("are they rpm declared as rad/s" in w for w in warns)
    assert any("mine.csv" in r.getMessage() for r in caplog.records)


def test_ingest_csv_states_its_units_and_reads_back(tmp_path: Path) -> None:
    rec = DATA / "backlash.blf"
    out = tmp_path / "t.csv"
    assert main(["ingest", str(rec), "--out", str(out)]) == 0
    head = out.read_text().splitlines()[0]
    assert head.startswith("time [s],torque [N·m],") and "speed_in [rad/s]" in head
    from pipelines.recordings.ingest import read_signal_table

    back = read_signal_table(out)
    ref = ingest(rec, DATA / "backlash.blf.signals.toml").table
    for c in ("time", "torque", "speed_in", "speed_out"):
        np.testing.assert_allclose(back[c].to_numpy(float), ref[c].to_numpy(float),
                                   rtol=1e-12, equal_nan=True)


def test_an_engine_speed_gets_its_measured_ratio(tmp_path: Path) -> None:
    """When the drive side is only the engine speed (EEC1), the proposal measures its ratio
    to the p.t.o. speed from the record instead of leaving 1.0 (a foreign recording's fit
    with 1.0 is meaningless); the truth is Table 1's 3.52."""
    from pipelines.cli.init_signals import _measure_engine_ratio
    from pipelines.recordings.propose import Proposal, Source, render

    rec = _copy("backlash.blf", tmp_path)
    prop = Proposal(chosen={"torque": Source("PtoTorque.ShaftTorque", "N.m", 1000.0),
                            "speed_in": Source("EEC1.EngSpeed", "rpm", 100.0),
                            "speed_out": Source("PtoSpeed.SpeedOut", "rpm", 1000.0)})
    out = tmp_path / "m.toml"
    out.write_text(render(prop, recording=rec, kind="can", dbc=[str(DBC)], map_path=out),
                   encoding="utf-8")
    assert "ratio = 1.0   # CHECK: engine speed" in out.read_text(encoding="utf-8")
    ratio = _measure_engine_ratio(rec, out, prop)
    assert ratio == pytest.approx(3.52, rel=0.005)
    assert f"ratio = {ratio:.4g}   # CHECK" in out.read_text(encoding="utf-8")
    assert ingest(rec, out).table["speed_in"].notna().sum() > 1000
