"""Live-bus settings (issue 12 item 7): ``--bus-config FILE`` (alias ``--can-config``),
python-can's own environment and configuration files, their order, and the dead-bus message
naming the bitrate used; on python-can's virtual interface."""

from __future__ import annotations

import argparse
from pathlib import Path

import can
import can.util
import pytest

from pipelines.cli._bus import add_bus_options, bus_setup
from pipelines.cli.main import main
from sim.errors import PtoidError

ROOT = Path(__file__).resolve().parents[2]
SYN = ROOT / "data" / "synthetic"


@pytest.fixture(autouse=True)
def clean_can_env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    """No CAN_* variables and a home folder of the test's own (for ~/.canrc)."""
    import os

    for k in list(os.environ):
        if k.startswith("CAN_"):
            monkeypatch.delenv(k)
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    return home


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    p.add_argument("--interface")
    p.add_argument("--channel")
    add_bus_options(p)
    return p.parse_args(list(argv))


def test_order_options_file_environment_python_can_files(
        clean_can_env: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (clean_can_env / ".canrc").write_text("[default]\ninterface = virtual\nchannel = rc0\n"
                                          "bitrate = 125000\nfd = False\n")
    s = bus_setup(_args())
    assert (s.interface, s.channel, s.kwargs) == ("virtual", "rc0",
                                                  {"bitrate": 125000, "fd": False})
    assert s.origin["bitrate"] == "~/.canrc"
    # python-can's own load_config finds the same file and values
    pc = can.util.load_config()
    assert (pc["interface"], pc["channel"], pc["bitrate"], pc["fd"]) == ("virtual", "rc0",
                                                                         125000, False)
    monkeypatch.setenv("CAN_BITRATE", "250000")
    monkeypatch.setenv("CAN_CHANNEL", "env0")
    s = bus_setup(_args())
    assert (s.channel, s.kwargs["bitrate"], s.origin["bitrate"]) == ("env0", 250000,
                                                                     "CAN_BITRATE")
    assert can.util.load_config()["bitrate"] == 250000  # python-can: the environment first
    cfg = tmp_path / "isobus.ini"
    cfg.write_text("[default]\nbitrate = 500000\n[isobus]\nbitrate = 250000\nfd = true\n"
                   "data_bitrate = 2000000\nreceive_own_messages = true\n")
    s = bus_setup(_args("--bus-config", str(cfg)))
    assert (s.kwargs["bitrate"], s.origin["bitrate"]) == (500000, "isobus.ini")
    # python-can puts the environment before a file it is given; a file named on the command
    # line is meant, and wins here
    assert can.util.load_config(path=str(cfg), config={"interface": "virtual"})["bitrate"] \
        == 250000
    assert bus_setup(_args("--can-config", str(cfg))).kwargs["bitrate"] == 500000  # alias
    s = bus_setup(_args("--bus-config", str(cfg), "--bus-context", "isobus"))
    assert s.kwargs == {"bitrate": 250000, "fd": True, "data_bitrate": 2000000,
                        "receive_own_messages": True}
    s = bus_setup(_args("--bus-config", str(cfg), "--bitrate", "1000000", "--channel", "c9"))
    assert (s.kwargs["bitrate"], s.origin["bitrate"], s.channel) == (1000000, "--bitrate",
                                                                    "c9")
    monkeypatch.setenv("CAN_BITRATE_isobus", "125000")
    s = bus_setup(_args("--bus-context", "isobus"))
    assert (s.kwargs["bitrate"], s.origin["bitrate"]) == (125000, "CAN_BITRATE_isobus")
    monkeypatch.setenv("CAN_CONFIG", '{"fd": true, "data_bitrate": 4000000}')
    s = bus_setup(_args())
    assert (s.kwargs["fd"], s.kwargs["data_bitrate"], s.origin["fd"]) == (True, 4000000,
                                                                         "CAN_CONFIG")


@pytest.mark.parametrize(("env", "argv", "message"), [
    ({"CAN_BITRATE": "fast"}, [], "CAN_BITRATE: bitrate = 'fast': expected an integer bit/s"),
    ({"CAN_BITRATE": "12"}, [], "CAN_BITRATE 12: expected a bitrate from 5000"),
    ({"CAN_CONFIG": "{bitrate"}, [], "CAN_CONFIG: not JSON"),
    ({}, ["--bus-config", "INI", "--bus-context", "isobus"], "no [isobus] section"),
    ({}, ["--bus-config", "nowhere.ini"], "no such file"),
    ({"CAN_CONFIG": '{"data_bitrate": 2000000}'}, [], "CAN_CONFIG: data_bitrate without fd"),
])
def test_bad_settings_are_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                   env: dict[str, str], argv: list[str], message: str) -> None:
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    ini = tmp_path / "s.ini"
    ini.write_text("[default]\nbitrate = 250000\n")
    argv = [str(ini) if a == "INI" else a for a in argv]
    with pytest.raises(PtoidError) as exc:
        bus_setup(_args(*argv))
    assert message in str(exc.value) and "\n" not in str(exc.value)


def _map(tmp_path: Path) -> Path:
    m = tmp_path / "map.toml"
    text = (SYN / "linear.blf.signals.toml").read_text()
    m.write_text(text.replace('"../dbc/', f'"{(ROOT / "data" / "dbc").as_posix()}/'))
    return m


@pytest.mark.parametrize(("argv", "env", "says"), [
    (["--bitrate", "250000"], {}, "opened at 250000 bit/s (--bitrate)"),
    ([], {"CAN_BITRATE": "500000"}, "opened at 500000 bit/s (CAN_BITRATE)"),
    ([], {}, "opened at the interface's own bitrate (none given)"),
])
def test_dead_bus_names_the_bitrate(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                    capsys: pytest.CaptureFixture[str], argv: list[str],
                                    env: dict[str, str], says: str) -> None:
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    rc = main(["monitor", "--interface", "virtual", "--channel", "ptoid-dead-bus",
               "--signals", str(_map(tmp_path)), "--dead-after", "0.2", *argv])
    err = capsys.readouterr().err
    assert rc == 2 and "dead bus" in err and says in err, err
    assert "Traceback" not in err


def test_replay_takes_interface_and_channel_from_python_cans_environment(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("CAN_INTERFACE", "virtual")
    monkeypatch.setenv("CAN_CHANNEL", "ptoid-env-replay")
    monkeypatch.setenv("CAN_BITRATE", "250000")
    rx = can.Bus(interface="virtual", channel="ptoid-env-replay")
    try:
        assert main(["replay", str(SYN / "backlash.blf"), "--rate", "max"]) == 0
        out = capsys.readouterr().out
        assert "on virtual:ptoid-env-replay" in out
        got = 0
        while rx.recv(timeout=0) is not None:
            got += 1
        n = int(out.split(":")[1].split("frames")[0].replace(",", "").strip())
        assert got == n > 0  # every frame reached the bus named by the environment
    finally:
        rx.shutdown()
    monkeypatch.delenv("CAN_INTERFACE")
    assert main(["replay", str(SYN / "backlash.blf"), "--rate", "max"]) == 2
    assert "--interface: give the python-can interface" in capsys.readouterr().err


def test_replay_sends_brs_and_esi(tmp_path: Path) -> None:
    """CAN FD frames keep their bit rate switch and error state indicator on the bus."""
    import datetime as dt

    from pipelines.live.monitor import open_bus
    from pipelines.live.replay import replay
    from tests.io_vendor import blf_spec
    from tests.io_vendor.frames import Frame

    frames = [Frame(t_ns=(k + 1) * 10_000, bus=1, ident=0x100 + k, fd=True, brs=bool(k & 1),
                    esi=bool(k & 2), code=9, data=bytes(range(k, k + 12))) for k in range(8)]
    rec = blf_spec.write_blf(tmp_path / "fd.blf", frames, dt.datetime(2026, 7, 1, 12))
    tx = open_bus("virtual", "ptoid-brs", fd=True)
    rx = can.Bus(interface="virtual", channel="ptoid-brs")
    try:
        rep = replay(rec, tx, rate=None)
        got = [rx.recv(timeout=1) for _ in range(rep.frames)]
    finally:
        tx.shutdown()
        rx.shutdown()
    assert [(m.bitrate_switch, m.error_state_indicator, bytes(m.data)) for m in got] == \
        [(f.brs, f.esi, f.data) for f in frames]
