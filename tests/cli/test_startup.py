"""``ptoid`` starts at once: building the parser imports none of the heavy libraries.

Each check runs in a fresh interpreter (``sys.modules`` of the test process has them all).
No timing assertions: the times belong in benchmarks.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

#: top-level packages that parser construction, ``--help`` and ``--version`` must not import
HEAVY = ("numpy", "pandas", "scipy", "lmfit", "numba", "cantools", "can", "mcap",
         "matplotlib", "pyarrow", "dask", "distributed", "asammdf")

_LOADED = f"""
import json, sys
heavy = {HEAVY!r}
print(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}} & set(heavy))))
"""


def _python(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=False)


def _heavy_after(code: str) -> list[str]:
    proc = _python(code + _LOADED)
    assert proc.returncode == 0, proc.stderr
    loaded: list[str] = json.loads(proc.stdout.strip().splitlines()[-1])
    return loaded


def test_build_parser_imports_nothing_heavy() -> None:
    code = ("import pipelines.cli.main as m\n"
            "p = m.build_parser()\n"
            "names = set(p._subparsers._group_actions[0].choices)\n"
            "assert {'fit', 'report', 'batch', 'fatigue', 'monitor', 'sweep'} <= names, names\n")
    assert _heavy_after(code) == []


def test_help_of_ptoid_and_every_command_imports_nothing_heavy() -> None:
    code = ("import contextlib, io\n"
            "import pipelines.cli.main as m\n"
            "names = list(m.build_parser()._subparsers._group_actions[0].choices)\n"
            "for argv in [['--help']] + [[n, '--help'] for n in names]:\n"
            "    with contextlib.redirect_stdout(io.StringIO()) as out:\n"
            "        try:\n"
            "            m.main(argv)\n"
            "        except SystemExit as e:\n"
            "            assert e.code == 0, (argv, e.code)\n"
            "    assert 'usage: ptoid' in out.getvalue(), argv\n")
    assert _heavy_after(code) == []


def test_ptoid_help_subprocess() -> None:
    proc = subprocess.run([sys.executable, "-m", "pipelines.cli.main", "--help"],
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "fit" in proc.stdout and "--version" in proc.stdout


def test_import_ident_is_light() -> None:
    assert _heavy_after("import ident\n") == []


@pytest.mark.parametrize("argv", [["-m", "pipelines.cli.main", "--version"]])
def test_version(argv: list[str]) -> None:
    from importlib.metadata import version

    from pipelines.cli.main import FALLBACK_VERSION

    proc = subprocess.run([sys.executable, *argv], capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"ptoid {version('ptoid')}" == f"ptoid {FALLBACK_VERSION}"


def test_version_console_script() -> None:
    script = Path(sys.executable).with_name("ptoid")
    if not script.exists():
        pytest.skip("ptoid console script not installed beside this interpreter")
    proc = subprocess.run([str(script), "--version"], capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ptoid 0.1.0"


def test_version_imports_nothing_heavy() -> None:
    code = ("import contextlib, io\n"
            "import pipelines.cli.main as m\n"
            "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
            "    try:\n"
            "        m.main(['--version'])\n"
            "    except SystemExit as e:\n"
            "        assert e.code in (0, None), e.code\n"
            "assert out.getvalue().startswith('ptoid '), out.getvalue()\n")
    assert _heavy_after(code) == []


def test_light_choices_equal_the_library() -> None:
    from ident.models import MODELS
    from pipelines.cli import _choices

    assert list(_choices.MODELS) == list(MODELS)


def test_fit_option_choices_are_the_models() -> None:
    from ident.models import MODELS
    from pipelines.cli.main import build_parser

    sub = build_parser()._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    for name in ("fit", "report", "batch"):
        (model,) = [a for a in sub[name]._actions if a.dest == "model"]
        assert list(model.choices) == ["auto", *MODELS], name


def test_ident_fit_is_the_function_whatever_was_imported_first() -> None:
    code = """
import importlib, sys
import ident
assert 'lmfit' not in sys.modules
mod = importlib.import_module('ident.fit')          # the submodule first
assert callable(ident.fit) and ident.fit is mod.fit, ident.fit
from ident.fit import fit
assert fit is ident.fit
from ident import FitResult, fit as f2
assert f2 is fit and FitResult is sys.modules['ident.result'].FitResult
import ident.fit as f3
assert f3 is fit
from ident import fatigue
assert fatigue.__name__ == 'ident.fatigue'
print('ok')
"""
    proc = _python(code)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_user_error_is_one_line(tmp_path: Path) -> None:
    for argv in (["fit", str(tmp_path / "missing.blf")], ["modal"]):
        proc = subprocess.run([sys.executable, "-m", "pipelines.cli.main", *argv],
                              capture_output=True, text=True, timeout=300, check=False)
        assert proc.returncode == 2, (argv, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"ptoid {argv[0]}: error: "), lines
        assert "Traceback" not in proc.stderr


def test_modal_loads_neither_numba_nor_pandas() -> None:
    """``ptoid modal`` needs numpy and scipy.linalg only: checking a driveline encodes it
    with sim.layout, not the compiled kernel (issue 10: modal < 1.5 s)."""
    code = ("import contextlib, io\n"
            "from pipelines.cli.main import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    assert main(['modal', '--preset', 'table1-540', '--json']) == 0\n")
    assert set(_heavy_after(code)) <= {"numpy", "scipy"}


def test_verbose_and_quiet(capsys) -> None:  # type: ignore[no-untyped-def]
    """``-v`` says what each step did and how long it took on stderr; by default and with
    ``-q`` it does not; the results on stdout are the same."""
    from pipelines.cli.main import main

    rec = str(Path(__file__).resolve().parents[2] / "data" / "synthetic" / "linear.blf")
    outs = {}
    for flag in ("-v", None, "-q"):
        argv = ([flag] if flag else []) + ["fit", rec, "--no-operating-point"]
        rc = main(argv)
        cap = capsys.readouterr()
        outs[flag] = (rc, cap.out, cap.err)
    assert "ptoid: read " in outs["-v"][2] and "ptoid: fit: linear in " in outs["-v"][2]
    assert "ptoid: fit:" not in outs[None][2] and outs["-q"][2] == ""
    assert outs["-v"][0] == outs[None][0] == outs["-q"][0]
    strip = [o[1].split("[[Model selection]]")[0] for o in outs.values()]
    assert strip[0].count("[[Parameters]]") == 1
