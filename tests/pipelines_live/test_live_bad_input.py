"""Bad input of ptoid replay / monitor: clear message, non-zero exit, nothing lost."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pipelines.cli.main import main
from pipelines.live.monitor import DeadBusError, Monitor, monitor_bus, open_bus
from sim.errors import PtoidError

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic"
SIGNALS = DATA / "slip.blf.signals.toml"


def test_unknown_interface(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["monitor", "--interface", "bogus", "--channel", "x", "--signals",
                 str(SIGNALS)]) == 2
    err = capsys.readouterr().err
    assert "unknown CAN interface 'bogus'" in err and "virtual" in err
    assert main(["replay", str(DATA / "slip.blf"), "--interface", "bogus", "--channel",
                 "x"]) == 2


def test_interface_cannot_be_opened(capsys: pytest.CaptureFixture[str]) -> None:
    # a SocketCAN channel that does not exist (or no SocketCAN at all in this kernel)
    assert main(["monitor", "--interface", "socketcan", "--channel", "nosuchcan9",
                 "--signals", str(SIGNALS)]) == 2
    err = capsys.readouterr().err
    assert "cannot open CAN interface socketcan channel 'nosuchcan9'" in err
    assert "ip link show nosuchcan9" in err


def test_dead_bus_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert main(["monitor", "--interface", "virtual", "--channel", "ptoid-dead",
                 "--signals", str(SIGNALS), "--dead-after", "0.3", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "dead bus: no CAN frames for 0.3 s (no frame has arrived at all)" in err
    res = json.loads((out / "result.json").read_text())  # the result is still written
    assert res["status"] == "dead bus" and res["frames"] == 0


def test_dead_bus_after_frames_keeps_result() -> None:
    import can

    tx = open_bus("virtual", "ptoid-dead2")
    rx = open_bus("virtual", "ptoid-dead2")
    try:
        mon = Monitor(SIGNALS)
        tx.send(can.Message(arbitration_id=0x100, is_extended_id=False, data=bytes(8),
                            timestamp=0.0))
        with pytest.raises(DeadBusError, match="after 1 frames") as info:
            monitor_bus(rx, mon, dead_after=0.2)
        assert info.value.result.frames == 1  # type: ignore[attr-defined]
    finally:
        tx.shutdown()
        rx.shutdown()


def test_signals_map_without_torque(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                    ) -> None:
    text = SIGNALS.read_text()
    start = text.index("[channels.torque]")
    end = text.index("[channels.speed_in]")
    bad = tmp_path / "no-torque.signals.toml"
    bad.write_text(text[:start] + text[end:].replace("../dbc/", str(DATA.parent / "dbc") + "/"))
    bad.write_text(bad.read_text().replace('"../dbc/ptoid_synthetic.dbc"',
                                           f'"{DATA.parent / "dbc" / "ptoid_synthetic.dbc"}"'))
    with pytest.raises(PtoidError, match="needs a 'torque' channel"):
        Monitor(bad)
    assert main(["monitor", "--signals", str(bad), "--from", str(DATA / "slip.blf")]) == 2
    assert "channels.torque" in capsys.readouterr().err


def test_missing_recording_and_bus_args(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["monitor", "--signals", str(SIGNALS), "--from", "nope.blf"]) == 2
    assert "nope.blf: no such file" in capsys.readouterr().err
    assert main(["monitor", "--signals", str(SIGNALS)]) == 2
    assert "give --interface and --channel" in capsys.readouterr().err
    assert main(["replay", "nope.blf", "--interface", "virtual", "--channel", "x"]) == 2


def test_bad_rate(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["replay", str(DATA / "slip.blf"), "--interface", "virtual", "--channel", "x",
              "--rate", "-1"])
    assert "speed factor > 0 or 'max'" in capsys.readouterr().err


def test_replay_cli_virtual(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["replay", str(DATA / "slip.blf"), "--interface", "virtual", "--channel",
                 "ptoid-cli", "--rate", "max"]) == 0
    assert "6,807 frames" in capsys.readouterr().out
