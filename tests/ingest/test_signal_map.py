"""The channel map: validation messages and unit/ratio conversion."""

from __future__ import annotations

import math

import pytest

from pipelines.recordings.signals import load_signal_map, signal_map_from_dict, template
from sim.errors import ConfigError


def _map(**ch):  # type: ignore[no-untyped-def]
    return {"channels": ch}


def test_template_parses_for_every_kind(tmp_path) -> None:  # type: ignore[no-untyped-def]
    for kind in ("can", "mcap", "table"):
        p = tmp_path / f"{kind}.toml"
        p.write_text(template(kind))
        m = load_signal_map(p)
        assert set(m.channels) == {"torque", "speed_in", "speed_out"}


def test_rpm_with_ratio_is_referred_to_the_pto_shaft() -> None:
    m = signal_map_from_dict(_map(speed_in={"source": "EEC1.EngineSpeed", "unit": "rpm",
                                            "ratio": 3.52}))
    # 1900 rev/min at the engine = 539.8 rev/min at the p.t.o. = 56.52 rad/s
    f = m.channels["speed_in"].si_factor(None)
    assert 1900 * f == pytest.approx(1900 / 3.52 * math.pi / 30, rel=1e-12)


def test_torque_ratio_scale_and_kNm() -> None:
    m = signal_map_from_dict(_map(torque={"source": "T", "unit": "kN·m", "ratio": 2.0,
                                          "scale": -1.0}))
    assert m.channels["torque"].si_factor(None) == -2000.0


def test_dbc_unit_used_when_not_given() -> None:
    m = signal_map_from_dict(_map(speed_out={"source": "RearPTO.Speed"}))
    assert m.channels["speed_out"].si_factor("rpm") == pytest.approx(math.pi / 30)
    with pytest.raises(ConfigError, match="states no unit"):
        m.channels["speed_out"].si_factor("")


@pytest.mark.parametrize(("data", "field", "phrase"), [
    ({}, "channels", "no [channels"),
    (_map(torq={"source": "x"}), "channels.torq", "did you mean 'torque'"),
    (_map(torque={"unit": "N·m"}), "channels.torque.source", "missing source"),
    (_map(torque={"source": "x", "unit": "rpm"}), "channels.torque.unit", "measures speed"),
    (_map(torque={"source": "x", "unit": "furlong"}), "channels.torque.unit", "not known"),
    (_map(speed_in={"source": "x", "ratio": 0}), "channels.speed_in.ratio", "positive"),
    (_map(speed_in={"source": "x", "ratoi": 2}), "channels.speed_in.ratoi", "did you mean"),
    ({**_map(torque={"source": "x"}), "mcap": {"time_source": "wall"}}, "mcap.time_source",
     "log_time"),
    ({**_map(torque={"source": "x"}), "resample": {"rate_hz": -1}}, "resample.rate_hz",
     "positive"),
])
def test_bad_maps_name_the_field(data, field, phrase) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigError) as e:
        signal_map_from_dict(data, source="s.toml")
    assert field in str(e.value) and phrase in str(e.value) and "s.toml" in str(e.value)


def test_missing_file_suggests_init_signals(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigError, match="init-signals"):
        load_signal_map(tmp_path / "nope.toml")
