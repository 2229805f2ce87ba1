"""README.md's snippets run as written (issue 11, item 7).

Every ```python block of README.md runs on its own (no names from another block), in a
temporary folder where ``data/`` is the repository's; a block that must not run here (one
needing a live bus) carries the marker comment :data:`SKIP_MARKER` on its first line, and
the test counts the marked blocks, so a new one is a deliberate change. The console commands
whose printed numbers the README quotes are run and their numbers compared with the text.
"""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

from pipelines.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: first-line comment of a README block that the test must not run
SKIP_MARKER = "# readme-test: not run"
#: blocks carrying the marker today
N_MARKED = 0


def python_blocks(text: str) -> list[tuple[int, str]]:
    """(line number, code) of every ```python block of a Markdown text."""
    blocks = []
    for m in re.finditer(r"^```python[ \t]*\n(.*?)^```[ \t]*$", text, re.S | re.M):
        blocks.append((text.count("\n", 0, m.start()) + 1, m.group(1)))
    return blocks


BLOCKS = python_blocks(README.read_text(encoding="utf-8"))


def test_blocks_found_and_marked_ones_counted() -> None:
    text = README.read_text(encoding="utf-8")
    assert len(BLOCKS) == text.count("```python") >= 4  # none missed by the pattern
    marked = [line for line, code in BLOCKS if code.startswith(SKIP_MARKER)]
    assert len(marked) == N_MARKED, f"blocks marked not to run (README lines): {marked}"


@pytest.mark.parametrize("code", [c for _, c in BLOCKS],
                         ids=[f"README-line-{n}" for n, _ in BLOCKS])
def test_python_block_runs_as_written(code: str, tmp_path: Path,
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    if code.startswith(SKIP_MARKER):
        pytest.skip(code.splitlines()[0])
    (tmp_path / "data").symlink_to(ROOT / "data", target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("PTOID_CACHE_DIR", str(tmp_path / "cache"))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(README), "exec"), {"__name__": "__readme__"})  # noqa: S102
    assert not (set(p.name for p in tmp_path.iterdir()) - {"data", "cache"}), \
        "a README block wrote files into the working folder"


#: (command, what it prints, what README.md says): the README's numbers, from their commands
COMMANDS = [
    (["fleet", "--preset", "mower-fleet", "--stiffness", "4100"], "mode 1: f_n 2.69-4.45 Hz",
     ["ptoid fleet --preset\n  mower-fleet --stiffness 4100", "2.69–4.45 Hz"]),
    (["fleet", "--preset", "mower-fleet"], "mode 1: f_n 1.88-6.22 Hz",
     ["`ptoid fleet --preset mower-fleet`", "1.88–6.22 Hz"]),
    (["modal", "--preset", "table1-540"], "     1     3.2652     3.2488    0.1001",
     ["`ptoid modal --preset table1-540`", "f_n = 3.265 Hz, ν = 0.100"]),
    (["modal", "--preset", "table1-1000"], "     1     6.0492     5.9442    0.1855",
     ["`--preset table1-1000`", "6.049 Hz, ν = 0.186"]),
]


@pytest.mark.parametrize(("argv", "printed", "quoted"), COMMANDS,
                         ids=[" ".join(c[0]) for c in COMMANDS])
def test_quoted_numbers_come_from_their_commands(argv: list[str], printed: str,
                                                 quoted: list[str],
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    text = README.read_text(encoding="utf-8")
    for q in quoted:
        assert q in text, f"README.md no longer says {q!r}"
    assert main(argv) == 0
    assert printed in capsys.readouterr().out


def test_regress_tolerances_as_quoted(capsys: pytest.CaptureFixture[str]) -> None:
    assert "(k 1 %,\n  c 5 %, backlash/free play 5 % or 2 mrad" in \
        README.read_text(encoding="utf-8")
    with pytest.raises(SystemExit):
        main(["regress", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())  # as wrapped at any width
    assert "k 1%, c 5%, backlash/freeplay 5% or 0.002 rad" in help_text


def test_block_extraction_and_marker() -> None:
    text = ("a\n```python\nx = 1\n```\n\n```toml\ny = 2\n```\n"
            f"```python\n{SKIP_MARKER} (needs a CAN bus)\nbus.recv()\n```\n")
    blocks = python_blocks(text)
    assert blocks == [(2, "x = 1\n"), (9, f"{SKIP_MARKER} (needs a CAN bus)\nbus.recv()\n")]
    assert [c.startswith(SKIP_MARKER) for _, c in blocks] == [False, True]
