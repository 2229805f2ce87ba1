"""Generate the validation corpus: ``python -m tests.ident_corpus.generate OUTDIR``.

For every case of :mod:`.cases`: draw the driveline, the load and the sensor errors from a
seeded Generator, compute the true motion with :mod:`.reference` (closed form for linear
chains, hybrid solve_ivp for the non-linear shafts), run the sensor chain of
:mod:`.sensors`, and write the recording, its ``*.signals.toml`` channel map (as a user would
write it) and ``*.truth.json``. ``corpus.dbc`` is copied beside them. The output is
reproducible bit for bit (``manifest.json`` lists every file's SHA-256); only
``timing.json`` holds wall-clock times.

The default cache folder is ``.cache/ident_corpus/<hash of the generator sources and the
writer libraries' versions>/`` (:func:`cache_dir`, :func:`ensure_corpus`).

Load model (all cases): ``T_L(t) = T0 + Σ a_j·cos(2π·f_j·t + φ_j)`` with 40 broadband
components at log-uniform random frequencies in 0.5-15 Hz (Rayleigh amplitudes, ∝ f^−½),
12 components in 0.75-1.3·f_n (content at the natural frequency) and one or two stronger
discrete lines (a machine's periodic load) — non-commensurate, random phases: a
band-limited random field load. Its mean and level are set per element set from the
linear (in-contact) response so that the element acts (the play opens and both flanks are
hit, the clutch overruns, the slip clutch slips, the spring stiffens by ≥ 20 % over the
twist range); what the truth actually did is measured and stored under ``activity``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from . import reference as ref
from . import sensors as sn
from .cases import CASES, CORPUS_SEED, MODEL_PARAMETERS, Case

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SOURCES = ("cases.py", "generate.py", "reference.py", "sensors.py", "corpus.dbc")
DBC = HERE / "corpus.dbc"
RUN_IN = 2.0
OMEGA_540 = 540.0 / sn.RPM
#: start of the first recording (2026-05-04 06:00:00 UTC) and spacing between recordings
START_UNIX = 1777874400.0
START_STEP = 3600.0
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


# ------------------------------------------------------------------------------------------
# cache
# ------------------------------------------------------------------------------------------
def source_hash() -> str:
    """Hash of the generator sources, the reference laws and the writer libraries."""
    import can
    import mcap
    import scipy

    h = hashlib.sha256()
    for name in SOURCES:
        h.update(name.encode())
        h.update((HERE / name).read_bytes())
    h.update(ref.REFERENCE_MODELS.read_bytes())
    for v in (np.__version__, scipy.__version__, can.__version__, mcap.__version__):
        h.update(v.encode())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    return REPO / ".cache" / "ident_corpus" / source_hash()


def ensure_corpus(workers: int = 2) -> Path:
    """The cached corpus, generated first if missing (atomic rename of a temporary folder)."""
    out = cache_dir()
    if (out / "manifest.json").exists():
        return out
    tmp = out.with_name(out.name + f".tmp-{os.getpid()}")
    if tmp.exists():
        shutil.rmtree(tmp)
    generate(tmp, workers=workers)
    try:
        os.replace(tmp, out)
    except OSError:  # built concurrently by another process
        shutil.rmtree(tmp, ignore_errors=True)
    return out


# ------------------------------------------------------------------------------------------
# physics of one case
# ------------------------------------------------------------------------------------------
def load_shape(rng: np.random.Generator, fn: float) -> ref.Multisine:
    """Zero-mean, unit-SD band-limited random load shape (see the module docstring)."""
    fb = np.exp(rng.uniform(math.log(0.5), math.log(15.0), 40))
    ab = rng.rayleigh(1.0, 40) * fb ** -0.5
    lvl = float(np.sqrt(np.mean(ab ** 2)))
    fr = rng.uniform(0.75, 1.3, 12) * fn
    ar = rng.rayleigh(1.0, 12) * lvl
    nl = int(rng.integers(1, 3))
    fl = rng.uniform(0.5, 15.0, nl)
    al = rng.uniform(2.0, 4.0, nl) * lvl
    f = np.concatenate([fb, fr, fl])
    a = np.concatenate([ab, ar, al])
    ph = rng.uniform(0.0, 2.0 * math.pi, f.size)
    a = a / math.sqrt(0.5 * float(np.sum(a ** 2)))
    return ref.Multisine(0.0, f, a, ph)


def draw_physics(case: Case, rng: np.random.Generator) -> dict:
    p: dict = {"omega": OMEGA_540 * rng.uniform(0.97, 1.03),
               "k": rng.uniform(2000.0, 8000.0), "c": rng.uniform(20.0, 80.0),
               "I1": rng.uniform(5.0, 20.0), "I2": rng.uniform(20.0, 50.0)}
    if case.variant == "3as2":
        p["I0"] = p["I1"] * rng.uniform(0.25, 0.45)
        p["I1_engine"] = p["I1"] - p["I0"]
        p["k01"] = p["k"] * rng.uniform(80.0, 120.0)
        p["c01"] = rng.uniform(40.0, 120.0)
    p["g"] = p["I1"] * rng.uniform(0.5, 2.0) if case.drive == "governor" else 0.0
    return p


def linear_chain(case: Case, p: dict, load: ref.Multisine, k: float | None = None,
                 front_load: float = 0.0) -> ref.LinearChain:
    k = p["k"] if k is None else k
    if case.variant == "3as2":
        return ref.LinearChain([p["I0"], p["I1_engine"], p["I2"]], [p["k01"], k],
                               [p["c01"], p["c"]], 1, p["g"], p["omega"], load, front_load)
    return ref.LinearChain([p["I1"], p["I2"]], [k], [p["c"]], 0, p["g"], p["omega"], load)


def calibrate(case: Case, p: dict, shape: ref.Multisine, rng: np.random.Generator) -> dict:
    """Mean load, load level and element parameters from the linear in-contact response."""
    t = np.arange(0.0, RUN_IN + case.duration, 1.0 / 200.0)
    mo = linear_chain(case, p, shape).motion(t)
    yd = mo["twist"][-1]  # unit-load dynamic twist (static part 0: zero mean load)
    td = mo["torque"][-1]
    k = p["k"]
    m = case.model
    e: dict = {}
    if m == "linear":
        t0 = rng.uniform(300.0, 900.0)
        s = rng.uniform(0.15, 0.4) * t0
        if case.variant == "3as2":
            e["front_load"] = t0 * rng.uniform(0.3, 0.8)
    elif m == "hardening":
        t0 = rng.uniform(300.0, 800.0)
        s = rng.uniform(0.2, 0.45) * t0
        ymax = t0 / k + s * float(np.max(yd))
        e["k1"] = rng.uniform(0.6, 1.2) * k / ymax
    elif m in ("overrun", "freeplay-overrun"):
        # disengaged (linear estimate) when s·y_dyn < −T0/k; load SD/T0 drawn, then held
        # to a disengaged share of 3-15 % (load SD at most 2·T0)
        t0 = rng.uniform(150.0, 500.0)
        r = min(_held_ratio(-yd, 1.0 / k, rng.uniform(0.5, 1.3), 0.03, 0.15), 2.0)
        s = r * t0
        if m == "freeplay-overrun":
            e["freeplay"] = math.radians(rng.uniform(0.5, 3.0))
    elif m == "backlash":
        # the negative flank is hit when s·y_dyn < −(T0/k + 2·γ0): share held to 2-10 %
        # (load SD at most 2.5·T0)
        t0 = rng.uniform(100.0, 400.0)
        gap = math.radians(rng.uniform(0.5, 2.0))
        r = min(_held_ratio(-yd, 1.0 / k + 2.0 * gap / t0, rng.uniform(0.8, 1.8), 0.02,
                              0.10), 2.5)
        s = r * t0
        e["backlash"] = gap
    elif m == "slip":
        t0 = rng.uniform(300.0, 700.0)
        s = rng.uniform(0.3, 0.5) * t0
        share = rng.uniform(0.005, 0.02)
        ts = t0 + s * float(np.quantile(td, 1.0 - share))
        peak_load = t0 + s * float(np.max(shape.values(t)))
        e["slip_torque"] = min(ts, t0 + 0.9 * (peak_load - t0))
        if case.variant == "breakaway":
            e["breakaway_torque"] = 1.1 * e["slip_torque"]
    else:
        raise ValueError(m)
    e["T0"] = t0
    e["load_sd"] = s
    return e


def _held_ratio(x: np.ndarray, level: float, r: float, lo: float, hi: float) -> float:
    """Ratio r (load SD / mean load) such that P(r·x > level) lies in [lo, hi]."""
    share = float(np.mean(r * x > level))
    if share < lo:
        return level / float(np.quantile(x, 1.0 - lo))
    if share > hi:
        return level / float(np.quantile(x, 1.0 - hi))
    return r


def element_acts(model: str, act: dict) -> bool:
    """The element shows in the truth (margins above the checks of ``test_corpus.py``)."""
    if model == "backlash":
        return act["free_share"] >= 0.02 and act["negative_contact_share"] >= 0.01
    if model in ("overrun", "freeplay-overrun"):
        return act["disengaged_share"] >= 0.02 and act["disengagements"] >= 5
    if model == "slip":
        return act["slip_events"] >= 3
    if model == "hardening":
        return act["stiffness_rise"] >= 0.25
    return True


def stronger(model: str, e: dict) -> dict:
    """The next calibration attempt when the linear estimate fell short: a 25 % stronger
    load (threshold elements), a 6 % lower slip torque, a 30 % larger k1."""
    e = dict(e)
    if model == "slip":
        e["slip_torque"] = max(0.94 * e["slip_torque"], 1.05 * e["T0"])
        if "breakaway_torque" in e:
            e["breakaway_torque"] = 1.1 * e["slip_torque"]
    elif model == "hardening":
        e["k1"] *= 1.3
    else:
        e["load_sd"] *= 1.25
    return e


def law_for(case: Case, p: dict, e: dict):
    rm = ref.reference_models()
    k, c = p["k"], p["c"]
    if case.model == "backlash":
        return rm.BacklashLaw(k, c, e["backlash"])
    if case.model == "overrun":
        return rm.OneSidedLaw(k, c, gap=0.0, pitch=0.0 if case.variant == "sprag" else math.inf)
    if case.model == "freeplay-overrun":
        return rm.OneSidedLaw(k, c, gap=e["freeplay"], pitch=0.0)
    if case.model == "slip":
        return rm.SlipLaw(k, c, e["slip_torque"], e.get("breakaway_torque"))
    if case.model == "hardening":
        return rm.Smooth(k, c, e["k1"])
    raise ValueError(case.model)


def truth_motion(case: Case, p: dict, e: dict, shape: ref.Multisine
                 ) -> tuple[sn.TruthSignals, dict]:
    """The sensors' view of the true motion, and what the elements did in the record."""
    t0 = e["T0"]
    load = shape.scaled(e["load_sd"], mean=t0)
    om = p["omega"]
    t_a, t_b = RUN_IN, RUN_IN + case.duration
    grid = np.arange(t_a, t_b, 1e-3 if case.model != "linear" else 5e-3)
    act: dict = {}
    if case.model == "linear":
        ch = linear_chain(case, p, load, front_load=e.get("front_load", 0.0))
        j = ch.n - 1  # machine inertia; shaft j − 1 is the recorded one
        eng = ch.engine
        t0e = t0 + e.get("front_load", 0.0)

        def motion(t):
            return ch.motion(np.asarray(t, dtype=float))

        truth = sn.TruthSignals(
            shaft_torque=lambda t: motion(t)["torque"][-1],
            load_torque=load.values,
            omega_in=lambda t: motion(t)["omega"][eng],
            omega_out=lambda t: motion(t)["omega"][j],
            machine_angle=lambda t: (lambda m: (m["phi"][j], m["omega"][j]))(motion(t)),
            engine_torque=lambda t: t0e - p["g"] * (motion(t)["omega"][eng] - om),
            omega_mean=om)
        tw = motion(grid)["twist"][-1]
        act["twist_range_rad"] = [float(tw.min()), float(tw.max())]
        act["negative_twist_share"] = float(np.mean(tw < 0))
        return truth, act
    law = law_for(case, p, e)
    k_lin = p["k"]
    gap = e.get("backlash", e.get("freeplay", 0.0))
    if case.model == "hardening":
        y0 = ref.static_twist_hardening(p["k"], e["k1"], t0)
        k_lin = p["k"] + e["k1"] * y0
    ch = linear_chain(case, p, load, k=k_lin)
    x0 = ch.initial_two_inertia_state()
    if case.model == "hardening":
        x0[0] += y0 - t0 / k_lin
    x0[0] += gap
    hy = ref.HybridTwoInertia(p["I1"], p["I2"], law, p["g"], om, t0, load)
    sol = hy.solve(x0, t_b + 0.05)

    def chan(t):
        return sol.channels(np.asarray(t, dtype=float))

    truth = sn.TruthSignals(
        shaft_torque=lambda t: chan(t)["torque"],
        load_torque=load.values,
        omega_in=lambda t: chan(t)["omega1"],
        omega_out=lambda t: chan(t)["omega2"],
        machine_angle=sol.machine_angle,
        engine_torque=lambda t: t0 - p["g"] * (chan(t)["omega1"] - om),
        omega_mean=om)
    c = chan(grid)
    modes = c["mode"].astype(str)
    tw = c["twist"]
    act["twist_range_rad"] = [float(tw.min()), float(tw.max())]
    act["zero_torque_share"] = float(np.mean(c["torque"] == 0.0))
    sw = [(tt, tag, mode) for tt, tag, mode in sol.switches if t_a <= tt < t_b]
    act["switches"] = len(sw)
    if case.model == "backlash":
        act["free_share"] = float(np.mean(modes == "free"))
        act["negative_contact_share"] = float(np.mean(np.char.startswith(modes, "n-")))
    elif case.model in ("overrun", "freeplay-overrun"):
        act["disengaged_share"] = float(np.mean((modes == "overrun") | (modes == "free")))
        act["overrun_share"] = float(np.mean(modes == "overrun"))
        act["disengagements"] = int(sum(1 for s in sw if s[1] in ("free", "overrun")))
        act["memory_range_rad"] = [float(c["z"].min()), float(c["z"].max())]
    elif case.model == "slip":
        sl = np.char.startswith(modes, "slip")
        act["slipping_share"] = float(np.mean(sl))
        act["slip_events"] = int(sum(1 for s in sw if s[2].startswith("slip")))
        act["accumulated_slip_rad"] = float(c["z"][-1] - c["z"][0])
    elif case.model == "hardening":
        ymax = float(np.max(np.abs(tw)))
        act["stiffness_rise"] = e["k1"] * ymax / p["k"]
        act["static_twist_rad"] = y0
    return truth, act


def truth_parameters(case: Case, p: dict, e: dict) -> dict:
    """What a two-inertia fit should find (SI, p.t.o.-referred)."""
    out = {"k": p["k"], "c": p["c"], "I1": p["I1"], "I2": p["I2"]}
    for name in MODEL_PARAMETERS[case.model]:
        if name not in out:
            out[name] = e[name]
    if "breakaway_torque" in e:
        out["breakaway_torque"] = e["breakaway_torque"]
    return out


def natural_frequency(case: Case, p: dict, e: dict) -> tuple[float, float]:
    """(f_n Hz, damping ratio) of the truth: two-inertia formula in contact (hardening: at
    the static twist of the mean load); three inertias: the lower undamped natural frequency
    of the three-inertia linear chain (eigenvalues of K·φ = ω²·M·φ)."""
    k = p["k"]
    if case.model == "hardening":
        k = k + e["k1"] * ref.static_twist_hardening(p["k"], e["k1"], e["T0"])
    if case.variant == "3as2":
        ch = linear_chain(case, p, ref.Multisine(0.0, [], [], []))
        fn = float(ch.natural_frequencies_hz()[0])
    else:
        fn = math.sqrt(k * (1.0 / p["I1"] + 1.0 / p["I2"])) / (2.0 * math.pi)
    i_red = 1.0 / (1.0 / p["I1"] + 1.0 / p["I2"])
    return fn, p["c"] / (2.0 * math.sqrt(k * i_red))


# ------------------------------------------------------------------------------------------
# files
# ------------------------------------------------------------------------------------------
def signals_toml(case: Case, fname: str) -> str:
    """The channel map a user writes for this recording."""
    rate = float(case.torque_hz)
    head = (f"# Channel map of {fname} (ident corpus, tests/ident_corpus)\n"
            f"description = \"{case.name}: tractor J1939 bus + torque telemetry\"\n")
    if case.fmt == "mcap":
        speed_out = ("/machine/wheel_speed.speed_rpm" if case.machine != "isobus"
                     else "/isobus/rear_pto.speed_rpm")
        return head + f"""
[mcap]
time_source = "header"

[resample]
rate_hz = {rate}

[channels.torque]
source = "/daq/torque.shaft_torque"
unit = "N·m"

[channels.speed_in]
source = "/j1939/eec1.engine_speed_rpm"
unit = "rpm"
ratio = 3.52

[channels.speed_out]
source = "{speed_out}"
unit = "rpm"

[channels.load_torque]
source = "/daq/torque.load_torque"
unit = "N·m"
"""
    speed_out = ("MachineSpeed.MachShaftSpeed" if case.machine != "isobus"
                 else "PTO_RearShaft.RearPTOOutputShaftSpeed")
    return head + f"""dbc = ["corpus.dbc"]

[resample]
rate_hz = {rate}

[channels.torque]
source = "TorqueTelemetry.ShaftTorque"
unit = "N.m"

[channels.speed_in]
source = "EEC1.EngSpeed"
unit = "rpm"
ratio = 3.52

[channels.speed_out]
source = "{speed_out}"
unit = "rpm"

[channels.load_torque]
source = "TorqueTelemetry.LoadTorque"
unit = "N.m"

# not mapped: EEC1.ActualEngPercentTorque (SPN 513, reference torque 700 N·m)
"""


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, np.floating | np.integer):
        return _jsonable(x.item())
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return x


def draw_truth(index: int) -> tuple[Case, dict, dict, ref.Multisine, sn.TruthSignals, dict,
                                    np.random.Generator]:
    """Case ``index``'s physics ``p``, element settings ``e``, load shape, true motion and
    activity, and its Generator as the sensor chain continues it."""
    case = CASES[index]
    rng = np.random.default_rng([CORPUS_SEED, index])
    p = draw_physics(case, rng)
    fn_guess = math.sqrt(p["k"] * (1 / p["I1"] + 1 / p["I2"])) / (2 * math.pi)
    shape = load_shape(rng, fn_guess)
    e = calibrate(case, p, shape, rng)
    for attempt in range(1, 6):  # noqa: B007 (reported below)
        truth, act = truth_motion(case, p, e, shape)
        if element_acts(case.model, act):
            break
        e = stronger(case.model, e)
    else:
        raise RuntimeError(f"{case.name}: the element does not act in the record: {act}")
    act["calibration_attempts"] = attempt
    return case, p, e, shape, truth, act, rng


def record_start(index: int) -> float:
    """Unix time of case ``index``'s first logged frame, s."""
    return START_UNIX + START_STEP * index + 0.25


def write_recording(index: int, truth: sn.TruthSignals, rng: np.random.Generator,
                    setup: sn.SensorSetup, outdir: Path) -> tuple[str, int, dict]:
    """Case ``index``'s sensor chain on ``truth`` (draws from ``rng``), written to
    ``outdir`` with its channel map; returns (file name, frames written, stream info)."""
    case = CASES[index]
    streams, info = sn.make_streams(truth, rng, setup, t_start=RUN_IN, duration=case.duration,
                                    start_unix=record_start(index), eec1_hz=case.eec1_hz,
                                    machine=case.machine, machine_hz=case.machine_hz,
                                    torque_hz=case.torque_hz, bus2=case.bus2)
    fname = f"{case.name}.{case.fmt}"
    if case.fmt == "mcap":
        n = sn.write_mcap(outdir / fname, streams)
    else:
        n = sn.write_can(outdir / fname, streams, case.fmt)
    (outdir / f"{fname}.signals.toml").write_text(signals_toml(case, fname))
    return fname, n, info


def build_case(index: int, outdir: str) -> tuple[str, float]:
    """Generate one recording with its channel map and truth; returns (name, seconds)."""
    t_wall = time.perf_counter()
    out = Path(outdir)
    case, p, e, shape, truth, act, rng = draw_truth(index)
    setup = sn.draw_setup(rng, case.duration, case.gaps)
    start = record_start(index)
    fname, n, info = write_recording(index, truth, rng, setup, out)
    params = truth_parameters(case, p, e)
    fn, zeta = natural_frequency(case, p, e)
    gain = setup.gain
    apparent = {name: v * gain for name, v in params.items()
                if name in ("k", "c", "I1", "I2", "slip_torque", "breakaway_torque", "k1")}
    truth_doc = {
        "case": case.name, "index": index, "file": fname, "signals": f"{fname}.signals.toml",
        "format": case.fmt, "model": case.model, "variant": case.variant,
        "in_model": case.in_model, "duration_s": case.duration,
        "pitch": (0.0 if case.variant == "sprag" else math.inf)
        if case.model in ("overrun", "freeplay-overrun") else None,
        "parameters": params, "natural_frequency_hz": fn, "damping_ratio": zeta,
        "three_inertia": ({"I0": p["I0"], "I1_engine": p["I1_engine"], "k01": p["k01"],
                           "c01": p["c01"], "front_load_Nm": e.get("front_load"),
                           "natural_frequencies_hz": linear_chain(
                               case, p, ref.Multisine(0.0, [], [], [])
                           ).natural_frequencies_hz().tolist()}
                          if case.variant == "3as2" else None),
        "apparent_with_gain": apparent,
        "drive": {"type": case.drive, "governor_g": p["g"], "mean_speed_rad_s": p["omega"],
                  "mean_torque_Nm": e["T0"] + e.get("front_load", 0.0)},
        "load": {"mean_Nm": e["T0"], "sd_Nm": e["load_sd"],
                 "freq_hz": shape.freq_hz, "amp_Nm": shape.amp * e["load_sd"],
                 "phase_rad": shape.phase, "time_origin_s": -RUN_IN},
        "activity": act,
        "sensors": {"case": {k: getattr(case, k) for k in
                             ("eec1_hz", "machine", "machine_hz", "torque_hz", "bus2")},
                    **setup.to_dict(), **info, "frames_written": n,
                    "engine_ratio": sn.ENGINE_RATIO, "start_unix_s": start,
                    "record_starts_at_truth_time_s": RUN_IN},
        "generator": {"seed": [CORPUS_SEED, index]},
    }
    (out / f"{case.name}.truth.json").write_text(json.dumps(_jsonable(truth_doc), indent=1))
    return case.name, time.perf_counter() - t_wall


def _cost(i: int) -> float:
    c = CASES[i]
    return c.duration * (1.0 if c.model == "linear" else 6.0)


def generate(outdir: str | os.PathLike[str], workers: int = 2,
             only: list[str] | None = None) -> dict:
    """Write the corpus into ``outdir``; returns the timing summary."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(DBC, out / "corpus.dbc")
    idx = [i for i, c in enumerate(CASES) if only is None or c.name in only]
    idx.sort(key=_cost, reverse=True)
    t0 = time.perf_counter()
    times: dict[str, float] = {}
    if workers >= 1:
        # always in spawned workers with one BLAS thread each (the workers share the cores;
        # the children read the variables when they import numpy): the BLAS kernels then
        # do not depend on the parent process, and the output is the same bit for bit
        saved = {v: os.environ.get(v) for v in THREAD_VARS}
        os.environ.update({v: "1" for v in THREAD_VARS})
        try:
            with ProcessPoolExecutor(max(1, workers), mp_context=get_context("spawn")) as ex:
                for name, s in ex.map(build_case, idx, [str(out)] * len(idx)):
                    times[name] = s
        finally:
            for v, old in saved.items():
                if old is None:
                    os.environ.pop(v, None)
                else:
                    os.environ[v] = old
    else:  # workers = 0: in this process (debugging)
        for i in idx:
            name, s = build_case(i, str(out))
            times[name] = s
    total = time.perf_counter() - t0
    files = sorted(p for p in out.iterdir() if p.name not in ("manifest.json", "timing.json"))
    manifest = {"source_hash": source_hash(), "cases": [CASES[i].name for i in sorted(idx)],
                "files": {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in files}}
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1))
    timing = {"total_s": total, "workers": workers, "per_case_s": times}
    (out / "timing.json").write_text(json.dumps(timing, indent=1))
    return timing


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.ident_corpus.generate",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("outdir", nargs="?", help="output folder (default: the cache folder)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--only", nargs="*", help="case names")
    a = ap.parse_args(argv)
    out = Path(a.outdir) if a.outdir else cache_dir()
    timing = generate(out, workers=a.workers, only=a.only)
    print(f"{len(timing['per_case_s'])} recordings in {out} in {timing['total_s']:.1f} s "
          f"({a.workers} workers)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
