"""``ptoid fit --torque-zero``: the transducer zero's uncertainty reaches the slip torque of a
one-way slip (1:1, ``ident.fit._zero_offset``), and a bad value is refused by name."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from pipelines.cli.main import main

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic"


@pytest.mark.parametrize("value", ["-1", "nan", "inf"])
def test_bad_torque_zero_is_refused(value: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["fit", str(DATA / "linear.blf"), "--torque-zero", value]) == 2
    err = capsys.readouterr().err
    assert "--torque-zero" in err and "≥ 0 N·m" in err and "Traceback" not in err


def test_torque_zero_widens_a_one_way_slip_torque(tmp_path: Path) -> None:
    out = {}
    for u in ("0", "20"):
        j = tmp_path / f"fit{u}.json"
        main(["fit", str(DATA / "slip.blf"), "--model", "slip", "--torque-zero", u,
              "--json", str(j)])
        out[u] = json.loads(j.read_text())
    p0, p20 = out["0"]["parameters"], out["20"]["parameters"]
    assert "one direction only" in " ".join(out["0"]["notes"])
    widened = [n for n in ("slip_torque", "breakaway_torque") if p0[n]["stderr"] is not None]
    assert "slip_torque" in widened
    for name in widened:
        assert p20[name]["value"] == p0[name]["value"]
        assert p20[name]["stderr"] == pytest.approx(math.hypot(p0[name]["stderr"], 20.0),
                                                    rel=1e-9)
    assert p20["k"]["stderr"] == p0["k"]["stderr"]
