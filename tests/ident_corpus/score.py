"""Fit every corpus recording with ``ident.fit`` and score it against the truth.

``python -m tests.ident_corpus.score [--corpus DIR] [--workers 2] [--json OUT]`` prints one
row per case (file format, length, true/fitted model, relative errors, interval coverage,
reliability, fit time) and the overall figures, with the tolerances of ``test_corpus.py``.
The fit is called exactly as a user would: ``ident.fit(ingest(file, signals).table)`` with
default options; the truth is read only afterwards, for scoring.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import sys
import time
import traceback
from pathlib import Path

from .cases import CASES, MODEL_PARAMETERS

#: generous guard against a hung fit (recorded as an error; not a timing assertion)
FIT_GUARD_S = 900.0
SHORT = {"backlash": "γ0", "freeplay": "fp", "slip_torque": "Ts", "k1": "k1"}


def fit_case(corpus: str, case_name: str) -> dict:
    """Ingest and fit one recording (default options); a JSON-ready summary."""
    import ident
    from pipelines.recordings.ingest import ingest

    case = next(c for c in CASES if c.name == case_name)
    fname = f"{case.name}.{case.fmt}"
    out: dict = {"case": case.name, "file": fname, "format": case.fmt,
                 "duration_s": case.duration, "error": None}
    t0 = time.perf_counter()
    try:
        table = ingest(Path(corpus) / fname, Path(corpus) / f"{fname}.signals.toml").table
    except Exception as exc:  # reported per case
        out["error"] = f"ingest: {type(exc).__name__}: {exc}"
        return out
    out["ingest_s"] = time.perf_counter() - t0
    out["rows"] = int(len(table))
    t1 = time.perf_counter()
    try:
        res = ident.fit(table)
    except Exception as exc:
        out["error"] = f"fit: {type(exc).__name__}: {exc}"
        out["traceback"] = traceback.format_exc(limit=4)
        out["fit_s"] = time.perf_counter() - t1
        return out
    out["fit_s"] = time.perf_counter() - t1
    out.update({
        "model": res.model, "success": bool(res.success), "reliable": bool(res.reliable),
        "warnings": [str(w) for w in res.warnings], "message": str(res.message),
        "notes": [str(n) for n in res.notes],
        "parameters": {k: {"value": float(v.value),
                           "ci95": list(map(float, v.ci95)) if v.ci95 else None,
                           "vary": bool(v.vary)} for k, v in res.parameters.items()},
        "natural_frequencies": [float(x) for x in res.natural_frequencies],
        "natural_frequency_ci95": [list(map(float, c)) if c else None
                                   for c in res.natural_frequency_ci95],
        "inertia_source": str(res.inertia_source),
        "operating_stiffness": ({k: (list(map(float, v)) if k == "ci95" and v else v)
                                 for k, v in res.operating_stiffness.items()}
                                if res.operating_stiffness else None),
    })
    return out


def fit_all(corpus: str | os.PathLike[str], workers: int = 2,
            names: list[str] | None = None) -> dict[str, dict]:
    """Fit every case (a pool of ``workers`` processes); results by case name."""
    names = names or [c.name for c in CASES]
    # longest records first, for a balanced pool
    order = sorted(names, key=lambda n: -next(c.duration for c in CASES if c.name == n))
    jobs = [(str(corpus), n) for n in order]
    results: dict[str, dict] = {}
    if workers <= 1:
        for j in jobs:
            results[j[1]] = fit_case(*j)
        return results
    ctx = mp.get_context("spawn")
    with ctx.Pool(workers) as pool:
        pending = {j[1]: pool.apply_async(fit_case, j) for j in jobs}
        for n, fut in pending.items():
            try:
                results[n] = fut.get(timeout=FIT_GUARD_S)
            except mp.TimeoutError:
                results[n] = {"case": n, "error": f"fit did not return within {FIT_GUARD_S} s"}
        pool.terminate()
    return results


def load_truths(corpus: str | os.PathLike[str]) -> dict[str, dict]:
    out = {}
    for c in CASES:
        p = Path(corpus) / f"{c.name}.truth.json"
        out[c.name] = json.loads(p.read_text())
    return out


def k_operating(truth: dict) -> float:
    """A hardening record's true tangent stiffness at the static twist of its mean load,
    k + k1·|y0|, N·m/rad (the physical value, without the gain error)."""
    p = truth["parameters"]
    return p["k"] + p["k1"] * abs(truth["activity"]["static_twist_rad"])


def _rel(value: float | None, truth: float) -> float:
    if value is None or not math.isfinite(value):
        return math.inf
    return abs(value - truth) / abs(truth)


def evaluate(results: dict[str, dict], truths: dict[str, dict], tol: dict) -> dict:
    """Per-case errors, checks and coverage, and the overall figures.

    ``tol``: relative tolerances by parameter name plus ``"fn"``; parameters of the element
    set are checked only where the model was selected right; I1, I2 and f_n everywhere.
    Coverage: every varied physical parameter of the true model plus I1 and I2, in every
    case; a parameter the fit does not report, or reports without an interval, does not
    cover.
    """
    rows = []
    n_cov = n_par = 0
    for name, tr in truths.items():
        r = results.get(name, {"error": "not fitted"})
        true_model = tr["model"]
        fitted = r.get("model")
        model_ok = fitted == true_model and r.get("error") is None
        par = r.get("parameters", {})
        errs: dict[str, float] = {}
        ok: dict[str, bool] = {}
        cover: dict[str, bool] = {}
        names = list(MODEL_PARAMETERS[true_model]) + ["I1", "I2"]
        for p in names:
            t = tr["parameters"][p]
            est = par.get(p)
            errs[p] = _rel(est["value"] if est else None, t)
            if p in ("I1", "I2") or model_ok:
                ok[p] = errs[p] <= tol[p]
            ci = est.get("ci95") if est else None
            cover[p] = bool(ci) and ci[0] <= t <= ci[1]
            n_par += 1
            n_cov += int(cover[p])
        fns = r.get("natural_frequencies") or []
        errs["fn"] = _rel(fns[0] if fns else None, tr["natural_frequency_hz"])
        ok["fn"] = errs["fn"] <= tol["fn"]
        if true_model == "hardening" and model_ok:
            # the tangent stiffness at the operating point (ident.operating), which the
            # transducer's zero does not move: not one of the parameters, so it is
            # scored beside them (its own check) and left out of the coverage count
            op = r.get("operating_stiffness") or {}
            t = k_operating(tr)
            errs["k_op"] = _rel(op.get("value"), t)
            ok["k_op"] = errs["k_op"] <= tol["k"]
            ci = op.get("ci95")
            cover_op = bool(ci) and ci[0] <= t <= ci[1]
        else:
            cover_op = None
        if tr.get("pitch") is not None and model_ok:
            # the overrun clutch's kind: a sprag (p = 0) or the paper's memory (p = ∞)
            fp = (par.get("pitch") or {}).get("value")
            ok["pitch"] = fp is not None and float(fp) == float(tr["pitch"])
        rows.append({
            "case": name, "format": tr["format"], "duration_s": tr["duration_s"],
            "true_model": true_model, "variant": tr["variant"], "in_model": tr["in_model"],
            "fitted_model": fitted, "model_ok": model_ok, "errors": errs, "ok": ok,
            "covered": cover, "reliable": r.get("reliable"), "error": r.get("error"),
            "warnings": r.get("warnings", []), "fit_s": r.get("fit_s"),
            "k_op_covered": cover_op,
        })
    from scipy.stats import binom

    n_cases = len(rows)
    right = sum(r["model_ok"] for r in rows)

    def worst(key: str, only_ok_model: bool) -> float:
        v = [r["errors"][key] for r in rows if key in r["errors"]
             and (r["model_ok"] or not only_ok_model)]
        return max(v) if v else float("nan")

    summary = {
        "cases": n_cases, "model_right": right, "model_right_share": right / n_cases,
        "coverage_n": n_par, "coverage_hits": n_cov,
        "coverage_share": n_cov / n_par if n_par else float("nan"),
        "coverage_binom_min": int(binom.ppf(0.01, n_par, 0.95)) if n_par else 0,
        "worst_k": worst("k", True), "worst_c": worst("c", True),
        "worst_I1": worst("I1", False), "worst_I2": worst("I2", False),
        "worst_fn": worst("fn", False), "worst_k_op": worst("k_op", True),
        "k_op_ok": sum(bool(r["ok"].get("k_op")) for r in rows),
        "k_op_n": sum("k_op" in r["ok"] for r in rows),
        "k_op_covered": sum(bool(r["k_op_covered"]) for r in rows),
        "unreliable_in_model": [r["case"] for r in rows
                                if r["in_model"] and r["reliable"] is not True],
        "failed_checks": sum(1 for r in rows for v in r["ok"].values() if not v),
        "errors": {r["case"]: r["error"] for r in rows if r["error"]},
        "fit_s_total": sum(r["fit_s"] or 0.0 for r in rows),
        "fit_s_max": max((r["fit_s"] or 0.0) for r in rows),
    }
    return {"rows": rows, "summary": summary}


def _pct(x: float) -> str:
    if x is None or not math.isfinite(x):
        return "   —  "
    return f"{100 * x:6.2f}" if x < 10 else "  >999"


def table(ev: dict, tol: dict, model_share: float = 0.95) -> str:
    """The score table as text."""
    lines = []
    head = (f"{'case':22s} {'fmt':4s} {'len':>4s} {'true → fitted':38s} {'k%':>6s} {'c%':>6s} "
            f"{'elem%':>11s} {'I1%':>6s} {'I2%':>6s} {'fn%':>6s}  {'covered (95% CI)':30s} "
            f"{'rel':3s} {'fit s':>6s}")
    lines += [head, "-" * len(head)]
    for r in ev["rows"]:
        e = r["errors"]
        el = [p for p in r["errors"] if p in SHORT]
        elem = f"{SHORT[el[0]]} {_pct(e[el[0]]).strip()}" if el else ""
        mark = lambda p, r=r: ("" if r["ok"].get(p, True) else "*")  # noqa: E731
        cov = " ".join(f"{SHORT.get(p, p)}{'✓' if v else '✗'}" for p, v in r["covered"].items())
        fitted = r["fitted_model"] or ("ERROR" if r["error"] else "?")
        mm = " " if r["model_ok"] else "✗"
        tm = r["true_model"] + ("(3)" if r["variant"] == "3as2" else "")
        rel = {True: "yes", False: "no"}.get(r["reliable"], "—")
        fs = f"{r['fit_s']:6.1f}" if r["fit_s"] is not None else "     —"
        lines.append(
            f"{r['case']:22s} {r['format']:4s} {r['duration_s']:4.0f} "
            f"{tm + ' → ' + fitted + mm:38s} {_pct(e['k']) + mark('k'):>6s} "
            f"{_pct(e['c']) + mark('c'):>6s} {elem + (mark(el[0]) if el else ''):>11s} "
            f"{_pct(e['I1']) + mark('I1'):>6s} {_pct(e['I2']) + mark('I2'):>6s} "
            f"{_pct(e['fn']) + mark('fn'):>6s}  {cov:30s} {rel:3s} {fs}")
        if r["error"]:
            lines.append(f"{'':22s}   error: {r['error'][:150]}")
    s = ev["summary"]
    lines += ["-" * len(head),
              "errors in % of the truth; * = outside the tolerance "
              + ", ".join(f"{k} {100 * v:g}%" for k, v in tol.items())
              + " (element parameters and k, c only where the model is right); "
              "(3) = three inertias fitted as two",
              f"model right: {s['model_right']}/{s['cases']} = {100 * s['model_right_share']:.1f} %"
              f" (need ≥ {100 * model_share:.0f} %)",
              f"interval coverage: {s['coverage_hits']}/{s['coverage_n']} = "
              f"{100 * s['coverage_share']:.1f} % (need ≥ 90 % and ≥ {s['coverage_binom_min']}"
              f" = 1 % quantile of Binomial({s['coverage_n']}, 0.95))",
              f"worst errors: k {_pct(s['worst_k']).strip()} %, c {_pct(s['worst_c']).strip()} "
              f"% (model right), I1 {_pct(s['worst_I1']).strip()} %, I2 "
              f"{_pct(s['worst_I2']).strip()} %, fn {_pct(s['worst_fn']).strip()} % (all)",
              f"hardening k at the operating twist (k + k1·|y0|) within "
              f"{100 * tol['k']:g} %: {s['k_op_ok']}/{s['k_op_n']} (worst "
              f"{_pct(s['worst_k_op']).strip()} %), intervals cover "
              f"{s['k_op_covered']}/{s['k_op_n']}",
              f"failed checks: {s['failed_checks']}; unreliable in-model cases: "
              f"{len(s['unreliable_in_model'])}; fit/ingest errors: {len(s['errors'])}",
              f"fit time: total {s['fit_s_total']:.0f} s, longest {s['fit_s_max']:.1f} s"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from . import generate
    from .test_corpus import MODEL_RIGHT_SHARE, TOLERANCES

    ap = argparse.ArgumentParser(prog="python -m tests.ident_corpus.score",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--corpus", help="corpus folder (default: the cache, generated if missing)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--only", nargs="*", help="case names")
    ap.add_argument("--json", help="write the per-case results and the figures here")
    a = ap.parse_args(argv)
    corpus = Path(a.corpus) if a.corpus else generate.ensure_corpus(a.workers)
    t0 = time.perf_counter()
    res = fit_all(corpus, a.workers, a.only)
    truths = {k: v for k, v in load_truths(corpus).items() if k in res}
    ev = evaluate(res, truths, TOLERANCES)
    print(table(ev, TOLERANCES, MODEL_RIGHT_SHARE))
    print(f"corpus {corpus}; {len(res)} fits in {time.perf_counter() - t0:.0f} s wall "
          f"({a.workers} workers)")
    if a.json:
        Path(a.json).write_text(json.dumps({"results": res, "evaluation": ev}, indent=1,
                                           default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
