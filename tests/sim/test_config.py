"""sim.config / sim.presets / pipelines.config: the TOML driveline schema and the presets."""

from __future__ import annotations

import copy
import math
import tomllib
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipelines.config import load_config
from sim.config import (
    config_from_dict,
    driveline_from_dict,
    excitation_from_dict,
)
from sim.elements import Backlash, FreePlay, HookesJoint, Overrun, SlipClutch
from sim.errors import ConfigError, StabilityError
from sim.excitation import Chirp, Constant, Harmonic, Impacts, RandomBand, Series, SpeedRamp
from sim.presets import load_preset, preset_names, preset_toml
from sim.simulate import simulate

TWO_PI = 2.0 * math.pi


def doc(name: str = "table1-540") -> dict[str, Any]:
    """A fresh, mutable parsed copy of a preset."""
    return copy.deepcopy(tomllib.loads(preset_toml(name)))


def linear_fn(d) -> tuple[float, float]:
    """f_n (Hz) and ν of a two-inertia linear driveline, eqs. 15-17."""
    i1, i2 = d.inertia_vector
    ir = 1.0 / (1.0 / i1 + 1.0 / i2)
    k, c = d.shafts[0].k, d.shafts[0].c
    return math.sqrt(k / ir) / TWO_PI, c / (2.0 * math.sqrt(k * ir))


# -- certified values: Crolla (1978) Table 1 and section 2 --------------------------------
def test_table1_540_referred_values():
    d = load_preset("table1-540").driveline
    i1, i2 = d.inertia_vector
    # the paper prints two decimals for inertias and whole N·m/rad for k: tolerance = ½ digit
    assert i1 == pytest.approx(13.63, abs=0.005)
    assert i2 == pytest.approx(34.07, abs=0.005)
    assert d.shafts[0].k == pytest.approx(4098, abs=0.5)
    assert d.shafts[0].c == pytest.approx(40.0, rel=1e-12)  # exact: 80 ‖ 80
    assert d.speed == pytest.approx(540 * TWO_PI / 60)
    fn, nu = linear_fn(d)
    assert fn == pytest.approx(3.27, abs=0.005)  # MODEL.md §7, printed to 2 decimals
    assert nu == pytest.approx(0.100, abs=0.0005)
    assert d.inertias[d.drive].name == "tractor"
    assert d.shafts[d.measured_shaft].name == "pto"


def test_table1_1000_referred_values():
    d = load_preset("table1-1000").driveline
    assert d.inertias[0].ratio == 1.9 and d.inertias[1].ratio == 0.95
    assert d.shafts[0].k == pytest.approx(4098, abs=0.5)
    assert d.shafts[0].c == pytest.approx(40.0)
    fn, nu = linear_fn(d)
    assert fn == pytest.approx(6.05, abs=0.005)
    assert nu == pytest.approx(0.186, abs=0.0005)
    assert d.speed == pytest.approx(1000 * TWO_PI / 60)


def test_table1_default_excitation():
    cfg = load_preset("table1-540")
    drive, load = cfg.excitation
    assert isinstance(drive, Constant) and drive.torque == 500 and drive.role == "drive"
    assert isinstance(load, Harmonic) and (load.mean, load.amplitude) == (500, 100)
    assert load.frequency == pytest.approx(linear_fn(cfg.driveline)[0], abs=0.01)


def test_mower_fleet_band():
    cfg = load_preset("mower-fleet")
    d, fleet = cfg.driveline, cfg.fleet
    assert d.inertia_vector[1] == 34.0 and d.shafts[0].k == 4100.0
    assert fleet["engine"] == "tractor" and fleet["shaft"] == "pto"
    assert fleet["engine_inertia"] == (0.5, 2.0) and fleet["k"] == (2000.0, 8000.0)
    assert fleet["engine_ratio"] == 3.52
    i2 = d.inertia_vector[1]

    def fn(ie: float, k: float) -> float:
        i1 = ie * fleet["engine_ratio"] ** 2
        return math.sqrt(k * (1 / i1 + 1 / i2)) / TWO_PI

    # MODEL.md §7: 2.7-4.5 Hz at k = 4100, 1.9-6.2 Hz over k; paper rounds to 0.1 Hz
    assert fn(2.0, 4100) == pytest.approx(2.7, abs=0.05)
    assert fn(0.5, 4100) == pytest.approx(4.5, abs=0.05)
    assert fn(2.0, 2000) == pytest.approx(1.9, abs=0.05)
    assert fn(0.5, 8000) == pytest.approx(6.2, abs=0.05)


def test_front_rear_layout():
    d = load_preset("front-rear").driveline
    assert [i.name for i in d.inertias] == ["front", "engine", "rear"]
    assert d.drive == 1 and d.measured_shaft == 1
    crank = d.shafts[0].segments[0]
    # "the crankshaft is ~100x stiffer than the driveline" (MODEL.md §5)
    assert crank.k_referred / d.shafts[1].k == pytest.approx(100, rel=0.02)
    m, _c, k = d.matrices()
    w = np.sort(np.sqrt(np.abs(np.linalg.eigvals(np.linalg.solve(m, k)))))
    assert w[0] < 1e-6 and w[1] > 0 and w[2] > w[1]  # rigid mode + two natural frequencies


@pytest.mark.parametrize("name", preset_names())
def test_every_preset_loads_and_simulates(name):
    cfg = load_preset(name)
    assert cfg.source == f"preset:{name}" and cfg.name == name
    res = simulate(cfg.driveline, cfg.excitation, 1.0, rate=500.0)
    f = res.frame
    assert len(f) == 501 and f["time"].iloc[-1] == pytest.approx(1.0)
    assert np.all(np.isfinite(f[["torque", "speed_in", "speed_out"]].to_numpy()))
    # started at the static state under the mean loads: the shaft carries ~ the mean load
    assert 300 < f["torque"].mean() < 700


def test_unknown_preset_lists_available():
    with pytest.raises(ConfigError, match="table1-540, table1-1000, mower-fleet, front-rear"):
        load_preset("table1-504")


# -- bad input names its field --------------------------------------------------------------
def _set(path: str, value: Any):
    """A mutation setting ``a.b[0].c`` (``None`` deletes)."""

    def mutate(d: dict[str, Any]) -> None:
        parts = path.replace("]", "").replace("[", ".").split(".")
        obj: Any = d
        for p in parts[:-1]:
            obj = obj[int(p)] if p.isdigit() else obj[p]
        last = parts[-1]
        if value is None:
            del obj[int(last) if last.isdigit() else last]
        else:
            obj[int(last) if last.isdigit() else last] = value

    return mutate


def _add_inertia(d):
    d["inertia"].append({"name": "rotor", "inertia": 2.0})


def _pto(**kw):
    def mutate(d):
        d["shaft"][0].update(kw)

    return mutate


BAD = [
    # (id, mutation, field, message)
    ("negative inertia", _set("inertia[1].inertia", -11.0), "inertia[1].inertia", "positive"),
    ("zero inertia", _set("inertia[0].inertia", 0), "inertia[0].inertia", "positive"),
    ("missing inertia value", _set("inertia[0].inertia", None), "inertia[0].inertia",
     "missing"),
    ("negative ratio", _set("inertia[0].ratio", -3.52), "inertia[0].ratio", "positive"),
    ("missing shaft", _add_inertia, "shaft[1]", "missing shaft"),
    ("no shaft at all", _set("shaft", None), "shaft[0]", "missing shaft"),
    ("one inertia", _set("inertia", [{"name": "a", "inertia": 1.0}]), "inertia",
     "at least two"),
    ("unknown element", _pto(clutch={"torque": 900}), "shaft[0].clutch", "backlash"),
    ("typo in key", _set("inertia[0].inertai", 1.1), "inertia[0].inertai",
     "did you mean 'inertia'"),
    ("typo in element key", _pto(backlash={"gap_dge": 1.5}), "shaft[0].backlash.gap_dge",
     "did you mean 'gap_deg'"),
    ("gap and gap_deg", _pto(backlash={"gap": 0.02, "gap_deg": 1.5}),
     "shaft[0].backlash.gap", "not both"),
    ("speed and speed_rpm", _set("speed", 56.5), "speed", "not both"),
    ("NaN inertia", _set("inertia[1].inertia", float("nan")), "inertia[1].inertia", "NaN"),
    ("NaN stiffness", _set("shaft[0].segments[1].k", float("nan")), "shaft[0].segments[1].k",
     "NaN"),
    ("infinite stiffness", _set("shaft[0].segments[0].k", float("inf")),
     "shaft[0].segments[0].k", "finite"),
    ("string for number", _set("inertia[0].inertia", "1.1"), "inertia[0].inertia",
     "expected a number"),
    ("bool for number", _set("inertia[0].inertia", True), "inertia[0].inertia",
     "expected a number"),
    ("element not a table", _pto(backlash=0.02), "shaft[0].backlash", "expected a table"),
    ("negative gap", _pto(backlash={"gap_deg": -1.0}), "shaft[0].backlash.gap_deg", "≥ 0"),
    ("backlash with free play", _pto(backlash={"gap": 0.01}, freeplay={"gap": 0.02}),
     "shaft[0].backlash", "cannot be combined"),
    ("breakaway below slip", _pto(slip={"torque": 1200, "breakaway": 1000}),
     "shaft[0].slip.breakaway", "at least the slip torque"),
    ("hooke at 95 deg", _pto(hooke={"angle_deg": 95}), "shaft[0].hooke.angle", "90°"),
    ("hooke arrangement typo", _pto(hooke={"angle_deg": 20, "arrangement": "in_phase"}),
     "shaft[0].hooke.arrangement", "did you mean 'in-phase'"),
    ("hooke with backlash", _pto(hooke={"angle_deg": 20}, backlash={"gap": 0.01}),
     "shaft[0].hooke", "linear segments only"),
    ("k and segments", _pto(k=4000), "shaft[0].k", "not both"),
    ("form typo", _pto(form="phisical"), "shaft[0].form", "did you mean 'physical'"),
    ("unknown drive", _set("drive", "engine"), "drive", "tractor, mower"),
    ("unknown measured shaft", _set("measured_shaft", "p.t.o"), "measured_shaft", "pto"),
    ("duplicate name", _set("inertia[1].name", "tractor"), "inertia[1].name", "duplicate"),
    ("reserved name", _set("inertia[1].name", "out"), "inertia[1].name", "reserved"),
    ("unknown top key", _set("speed_rmp", 540), "speed_rmp", "did you mean 'speed_rpm'"),
    ("single [inertia] table", _set("inertia", {"name": "a", "inertia": 1.0}), "inertia",
     "[[inertia]]"),
    ("unknown excitation type", _set("excitation[1].type", "harmonc"), "excitation[1].type",
     "did you mean 'harmonic'"),
    ("excitation unknown target", _set("excitation[1].target", "drum"),
     "excitation[1].target", "the driveline has tractor, mower"),
    ("excitation bad role", _set("excitation[0].role", "engine"), "excitation[0].role",
     "'drive', 'load'"),
    ("excitation typo", _set("excitation[1].frequncy", 3.0), "excitation[1].frequncy",
     "did you mean 'frequency'"),
    ("excitation negative frequency", _set("excitation[1].frequency", -3.27),
     "excitation[1].frequency", "positive"),
    ("torque and torque_kNm", _set("excitation[0].torque_kNm", 0.5), "excitation[0].torque",
     "not both"),
    ("fleet range decreasing", lambda d: d.update(fleet={"k": [8000, 2000]}), "fleet.k",
     "must not decrease"),
]


@pytest.mark.parametrize(("mutate", "field", "message"), [b[1:] for b in BAD],
                         ids=[b[0] for b in BAD])
def test_bad_input_names_field(mutate, field, message):
    d = doc()
    mutate(d)
    with pytest.raises(ConfigError) as info:
        config_from_dict(d, source="bad.toml")
    err = info.value
    assert err.field == field
    assert err.source == "bad.toml"
    text = str(err)
    assert text.startswith(f"bad.toml: {field}: ")
    assert message in text


def test_nan_literal_in_toml_text():
    text = preset_toml("table1-540").replace("inertia = 11.0", "inertia = nan")
    with pytest.raises(ConfigError, match=r"inertia\[1\]\.inertia: expected a number .*NaN"):
        driveline_from_dict(tomllib.loads(text), source="x.toml")


def test_unknown_element_lists_known_elements():
    d = doc()
    d["shaft"][0]["freewheel"] = {}
    with pytest.raises(ConfigError) as info:
        driveline_from_dict(d)
    for name in ("backlash", "freeplay", "overrun", "slip", "hardening", "hooke"):
        assert name in str(info.value)


def test_step_too_large_for_stability_names_dt():
    cfg = load_preset("table1-540")
    with pytest.raises(StabilityError) as info:
        simulate(cfg.driveline, cfg.excitation, 1.0, rate=10.0, dt=0.5)
    assert info.value.field == "dt" and "too large for stability" in str(info.value)


# -- units and elements ------------------------------------------------------------------------
def test_units_and_elements():
    d = doc()
    d["speed_rpm"] = 1000
    d["inertia"][0] = {"name": "tractor", "inertia": 1.1, "speed_rpm": 1900}
    d["shaft"][0].update(
        ratio=2.0,
        freeplay={"gap_deg": 3.0},
        overrun={"teeth": 24},
        slip={"torque_kNm": 1.2, "breakaway": 1500},
        hardening={"k1": 2e4},
    )
    dl = driveline_from_dict(d)
    assert dl.speed == pytest.approx(1000 * TWO_PI / 60)
    assert dl.inertias[0].ratio == pytest.approx(1.9)
    s = dl.shafts[0]
    assert s.freeplay == FreePlay(math.radians(3.0))
    assert s.overrun == Overrun(TWO_PI / 24)
    assert s.slip == SlipClutch(1200.0, 1500.0)
    assert s.gap_referred == pytest.approx(math.radians(3.0) / 2.0)
    # segments without their own ratio take the shaft's
    assert all(seg.ratio == 2.0 for seg in s.segments)
    assert s.k == pytest.approx(4 * 4097.56, rel=1e-5)


@pytest.mark.parametrize(("table", "pitch"), [({}, math.inf), ({"pitch": "inf"}, math.inf),
                                              ({"pitch": float("inf")}, math.inf),
                                              ({"pitch": 0}, 0.0),
                                              ({"pitch_deg": 15}, math.radians(15))])
def test_overrun_pitch_forms(table, pitch):
    d = doc()
    d["shaft"][0]["overrun"] = table
    assert driveline_from_dict(d).shafts[0].overrun == Overrun(pitch)


def test_backlash_total_play_and_hooke():
    d = doc()
    d["shaft"][0]["backlash"] = {"total_play_deg": 3.0}
    assert driveline_from_dict(d).shafts[0].backlash == Backlash(math.radians(1.5))
    d = doc()
    d["shaft"][0] = {"name": "pto", "k": 4098.0, "c": 40.0,
                     "hooke": {"angle_deg": 20, "arrangement": "out-of-phase",
                               "angle2_deg": 10, "phase_deg": 90}}
    s = driveline_from_dict(d).shafts[0]
    assert s.hooke == HookesJoint(math.radians(20), "out-of-phase", math.radians(10),
                                  math.radians(90), None)
    # one segment is split in two halves with the same series stiffness and damping
    assert len(s.segments) == 2
    assert s.k == pytest.approx(4098.0) and s.c == pytest.approx(40.0)


def test_every_excitation_type():
    d = doc()
    d["inertia"][0]["name"] = "tractor"
    d["excitation"] = [
        {"type": "constant", "torque_kNm": 0.5},
        {"type": "harmonic", "amplitude": 100, "frequency": 3.0, "phase_deg": 90},
        {"type": "chirp", "amplitude": 50, "f0": 1, "f1": 10, "duration": 5, "method": "log"},
        {"type": "random", "mean": 10, "rms": 20, "f_lo": 1, "f_hi": 20, "seed": 3},
        {"type": "impacts", "n": 4, "peak": 300, "width_deg": 20, "target": "mower"},
        {"type": "series", "dt": 0.5, "torque": [0, 1, 2, 3, 4]},
        {"type": "speed-ramp", "speed0_rpm": 0, "speed1_rpm": 540, "t0": 0, "t1": 2},
    ]
    dl = driveline_from_dict(d)
    ex = excitation_from_dict(d, dl)
    assert ex[0] == Constant(500.0)
    assert isinstance(ex[1], Harmonic) and ex[1].phase == pytest.approx(math.pi / 2)
    assert ex[1].role == "load"
    assert isinstance(ex[2], Chirp) and ex[2].method == "log"
    assert isinstance(ex[3], RandomBand) and ex[3].seed == 3
    assert isinstance(ex[4], Impacts) and ex[4].width == pytest.approx(math.radians(20))
    assert isinstance(ex[5], Series) and np.allclose(ex[5].time, [0, 0.5, 1, 1.5, 2])
    assert isinstance(ex[6], SpeedRamp) and ex[6].speed1 == pytest.approx(540 * TWO_PI / 60)
    # the list form gives the same
    assert excitation_from_dict(d["excitation"][:2], dl) == ex[:2]


def test_speed_ramp_refuses_role():
    d = doc()
    d["excitation"] = [{"type": "speed-ramp", "speed0": 0, "speed1": 56, "t1": 2,
                        "role": "drive"}]
    with pytest.raises(ConfigError) as info:
        config_from_dict(d)
    assert info.value.field == "excitation[0].role"


def test_input_dict_not_mutated():
    d = doc()
    before = copy.deepcopy(d)
    config_from_dict(d)
    assert d == before


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(1e-3, 1e3), st.floats(0.1, 10.0)), min_size=2,
                max_size=5))
def test_referral_property(parts):
    """Any valid chain refers every inertia as I·n² (eq. 3) and keeps the chain order."""
    d = {
        "inertia": [{"name": f"i{j}", "inertia": i, "ratio": n}
                    for j, (i, n) in enumerate(parts)],
        "shaft": [{"name": f"s{j}", "k": 1e4, "c": 10.0} for j in range(len(parts) - 1)],
    }
    dl = driveline_from_dict(d)
    assert np.allclose(dl.inertia_vector, [i * n * n for i, n in parts], rtol=1e-12)
    assert dl.drive == 0 and dl.measured_shaft == len(parts) - 2


# -- files (pipelines.config) -----------------------------------------------------------------
@pytest.mark.parametrize("name", preset_names())
def test_toml_file_round_trip(tmp_path, name):
    path = tmp_path / f"{name}.toml"
    path.write_text(preset_toml(name), encoding="utf-8")
    from_file = load_config(str(path))
    preset = load_preset(name)
    assert from_file.driveline == preset.driveline
    assert from_file.excitation == preset.excitation
    assert from_file.fleet == preset.fleet
    assert from_file.source == str(path)


def test_load_config_preset_name():
    assert load_config("table1-1000").driveline == load_preset("table1-1000").driveline


def test_toml_syntax_error_names_file_and_line(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\n[[inertia]]\nname = "tractor" inertia = 1.1\n')
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(path) in str(info.value) and "line 3" in str(info.value)


def test_missing_file_and_bad_spec(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_config(tmp_path / "absent.toml")
    with pytest.raises(ConfigError, match="neither a preset nor an existing file"):
        load_config("table-540")


def test_field_error_from_file_names_the_file(tmp_path):
    path = tmp_path / "neg.toml"
    path.write_text(preset_toml("table1-540").replace("inertia = 11.0", "inertia = -11.0"))
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(info.value).startswith(f"{path}: inertia[1].inertia: must be positive")
