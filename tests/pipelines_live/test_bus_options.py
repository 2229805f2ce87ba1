"""Bus settings of monitor and replay (issue 12: a 250 kbit/s ISOBUS bus needs its
bitrate; CAN FD its data bitrate; python-can's configuration file)."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from pipelines.cli._bus import add_bus_options, bus_settings
from sim.errors import PtoidError


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_bus_options(p)
    return p.parse_args(list(argv))


def test_options_become_bus_keywords(tmp_path: Path) -> None:
    assert bus_settings(_args()) == {}
    assert bus_settings(_args("--bitrate", "250000")) == {"bitrate": 250000}
    assert bus_settings(_args("--fd", "--bitrate", "500000", "--data-bitrate", "2000000")) == \
        {"bitrate": 500000, "fd": True, "data_bitrate": 2000000}
    cfg = tmp_path / "can.ini"
    cfg.write_text("[default]\ninterface = socketcan\nchannel = can0\nbitrate = 250000\n"
                   "fd = False\n")
    assert bus_settings(_args("--can-config", str(cfg))) == {"bitrate": 250000, "fd": False}
    assert bus_settings(_args("--can-config", str(cfg), "--bitrate", "500000"))["bitrate"] \
        == 500000


@pytest.mark.parametrize(("argv", "message"), [
    (["--data-bitrate", "2000000"], "give --fd as well"),
    (["--bitrate", "12"], "expected a bitrate from 5000"),
    (["--can-config", "nowhere.ini"], "no such file"),
])
def test_bad_bus_options(argv: list[str], message: str) -> None:
    with pytest.raises(PtoidError, match=message):
        bus_settings(_args(*argv))


def test_the_virtual_bus_opens_with_a_bitrate() -> None:
    from pipelines.live.monitor import open_bus

    bus = open_bus("virtual", "ptoid-test-bitrate", **bus_settings(_args("--bitrate",
                                                                          "250000")))
    bus.shutdown()
