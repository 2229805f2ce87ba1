"""``ptoid batch --out DIR`` never touches what it did not write (issue 13 item 1).

The scenario of the issue: a folder with a user's ``summary.csv``, ``linear.blf``,
``hooke.blf/notes.txt``, ``.draft.tmp`` and ``project/.build.tmp/a.o``; and, in a folder a
batch wrote, the same kind of files put there between runs.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from pipelines.cli.main import main

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic"


def _snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def _recordings(tmp: Path, names: tuple[str, ...] = ("linear.blf",)) -> list[str]:
    src = tmp / "in"
    src.mkdir()
    shutil.copytree(DATA.parent / "dbc", tmp / "dbc")  # the sidecars name ../dbc/
    out = []
    for name in names:
        shutil.copy(DATA / name, src / name)
        shutil.copy(DATA / f"{name}.signals.toml", src / f"{name}.signals.toml")
        out.append(str(src / name))
    return out


def _user_files(d: Path) -> None:
    (d / "summary.csv").write_text("my own summary\n")
    (d / "linear.blf").write_bytes(b"my own recording")
    (d / "hooke.blf").mkdir(exist_ok=True)
    (d / "hooke.blf" / "notes.txt").write_text("notes")
    (d / ".draft.tmp").write_text("draft")
    (d / "project" / ".build.tmp").mkdir(parents=True)
    (d / "project" / ".build.tmp" / "a.o").write_bytes(b"\x7fELF")


def test_a_folder_of_user_files_is_refused_untouched(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    recs = _recordings(tmp_path, ("linear.blf", "hooke.blf", "overrun.blf"))
    out = tmp_path / "out"
    out.mkdir()
    _user_files(out)
    before = _snapshot(out)
    for _ in range(2):
        assert main(["batch", *recs, "--out", str(out), "--model", "linear", "--workers", "1"]) == 2
        err = capsys.readouterr().err
        assert "holds files a ptoid batch did not write" in err and "summary.csv" in err
    assert _snapshot(out) == before
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [".draft.tmp", "hooke.blf", "linear.blf", "project", "summary.csv"])
    # --force writes beside them, but a summary.csv that is not the batch's still refuses
    assert main(["batch", *recs, "--out", str(out), "--force"]) == 2
    assert "summary.csv" in capsys.readouterr().err and _snapshot(out) == before
    (out / "summary.csv").unlink()
    del before["summary.csv"]
    assert main(["batch", recs[2], "--out", str(out), "--force", "--model", "linear",
                 "--workers", "1"]) == 0
    after = _snapshot(out)
    assert all(after[k] == v for k, v in before.items())  # nothing foreign changed
    assert (out / "overrun.blf" / "report.html").is_file()


def test_a_batch_folder_keeps_what_a_user_put_in_it(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]
                                                    ) -> None:
    recs = _recordings(tmp_path)
    out = tmp_path / "out"
    assert main(["batch", *recs, "--out", str(out), "--model", "linear", "--workers", "1"]) == 0
    capsys.readouterr()
    # between runs: notes in a report folder, a user's temporary files, a build folder
    (out / "linear.blf" / "notes.txt").write_text("notes")
    (out / ".draft.tmp").write_text("draft")
    (out / "linear.blf" / ".mine.tmp").write_text("mine")
    (out / "project" / ".build.tmp").mkdir(parents=True)
    (out / "project" / ".build.tmp" / "a.o").write_bytes(b"\x7fELF")
    # and what a killed run leaves: ptoid's own temporary names are swept
    (out / ".summary.csv.123-0123abcd.tmp").write_text("half")
    (out / ".linear.blf.456-89abcdef.tmp").mkdir()
    # a rerun with other settings replaces every report folder
    assert main(["batch", *recs, "--out", str(out), "--model", "overrun", "--workers", "1"]) == 0
    assert (out / "linear.blf" / "notes.txt").read_text() == "notes"  # carried over
    assert (out / "linear.blf" / ".mine.tmp").read_text() == "mine"
    assert (out / ".draft.tmp").read_text() == "draft"
    assert (out / "project" / ".build.tmp" / "a.o").read_bytes() == b"\x7fELF"
    assert not (out / ".summary.csv.123-0123abcd.tmp").exists()
    assert not (out / ".linear.blf.456-89abcdef.tmp").exists()
    assert (out / "linear.blf" / "report.html").is_file()
    assert "overrun" in (out / "linear.blf" / "result.json").read_text()  # the new run's


def test_a_user_file_in_a_report_folders_place_is_not_replaced(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    recs = _recordings(tmp_path)
    out = tmp_path / "out"
    assert main(["batch", *recs, "--out", str(out), "--model", "linear", "--workers", "1"]) == 0
    shutil.rmtree(out / "linear.blf")
    (out / "linear.blf").write_bytes(b"my own recording")  # where the report folder goes
    assert main(["batch", *recs, "--out", str(out), "--model", "overrun", "--workers", "1"]) != 0
    text = capsys.readouterr()
    assert "is not a report folder a ptoid batch wrote: not replaced" in text.out + text.err
    assert (out / "linear.blf").read_bytes() == b"my own recording"
    assert not list(out.glob(".linear.blf*"))


def test_a_changed_summary_is_not_overwritten(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    recs = _recordings(tmp_path)
    out = tmp_path / "out"
    assert main(["batch", *recs, "--out", str(out), "--model", "linear", "--workers", "1"]) == 0
    (out / "summary.csv").write_text("edited by hand\n")
    assert main(["batch", *recs, "--out", str(out), "--model", "overrun", "--workers", "1"]) == 2
    assert "summary.csv" in capsys.readouterr().err
    assert (out / "summary.csv").read_text() == "edited by hand\n"


def test_summary_links_are_safe_for_hostile_names(tmp_path: Path) -> None:
    """Issue 13 item 4: a recording named ``javascript:alert(1);x.blf`` (or with ``#``, ``?``)
    gets a relative, percent-encoded link to a report that exists, never a script URL."""
    import re
    from urllib.parse import unquote

    src = tmp_path / "in"
    src.mkdir()
    shutil.copytree(DATA.parent / "dbc", tmp_path / "dbc")
    names = ["javascript:alert(1);x.blf", "a#b.blf", "c?d.blf"]
    for n in names:
        shutil.copy(DATA / "linear.blf", src / n)
        shutil.copy(DATA / "linear.blf.signals.toml", src / f"{n}.signals.toml")
    out = tmp_path / "out"
    assert main(["batch", *[str(src / n) for n in names], "--out", str(out), "--model",
                 "linear", "--workers", "1"]) == 0
    page = (out / "summary.html").read_text(encoding="utf-8")
    hrefs = re.findall(r"href='([^']*)'", page)
    assert len(hrefs) == 3 and "javascript:" not in " ".join(hrefs).lower()
    for h in hrefs:
        assert h.startswith("./") and h.endswith("/report.html") and "#" not in h
        assert "?" not in h and (out / unquote(h[2:])).is_file(), h
