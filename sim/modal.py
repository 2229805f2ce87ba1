"""Linear modal analysis of a driveline chain (MODEL.md sections 2 and 5).

The driveline is linearised in contact (:meth:`sim.driveline.Driveline.matrices`: gaps
closed, clutches engaged and stuck, the hardening spring at its tangent stiffness, a
Hooke's joint at its mean ratio q = 1) and the free vibration ``M·θ'' + C·θ' + K·θ = 0``
is solved as a state-space eigenproblem. A free chain (no inertia fixed) has one rigid-body
mode, θ = const·1; it is removed exactly, not by a tolerance, by writing
``θ = a·1 + T·z`` with the columns of ``T`` M-orthogonal to ``1`` (the mean motion ``a``
then decouples because ``K·1 = C·1 = 0``). Inertias whose speed is prescribed (a governed
engine held at speed, a test-rig motor) can be fixed instead.

For two inertias the result reduces to the single-degree-of-freedom system of eqs. 15-17,
which :func:`equivalent_two_inertia` evaluates directly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import linalg

from sim.driveline import Driveline
from sim.errors import ConfigError

if TYPE_CHECKING:
    import pandas as pd

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class TwoInertia:
    """The equivalent single-degree-of-freedom system of a two-inertia driveline.

    Attributes
    ----------
    i1, i2 : float
        Referred tractor and machine inertias, kg·m².
    k : float
        Referred shaft stiffness, N·m/rad.
    c : float
        Referred shaft damping, N·m·s/rad.
    """

    i1: float
    i2: float
    k: float
    c: float = 0.0

    @property
    def inertia(self) -> float:
        """Equivalent inertia I, 1/I = 1/I1 + 1/I2 (eq. 15), kg·m²."""
        return 1.0 / (1.0 / self.i1 + 1.0 / self.i2)

    @property
    def omega_n(self) -> float:
        """Undamped natural frequency ω_n = √(k/I) (eq. 16), rad/s."""
        return math.sqrt(self.k / self.inertia)

    @property
    def natural_frequency(self) -> float:
        """Undamped natural frequency, Hz."""
        return self.omega_n / TWO_PI

    @property
    def damping_ratio(self) -> float:
        """Damping ratio ν = c / (2·√(k·I)) (eq. 17), dimensionless."""
        return self.c / (2.0 * math.sqrt(self.k * self.inertia))

    @property
    def damped_frequency(self) -> float:
        """Damped natural frequency ω_n·√(1 − ν²), Hz (0 when overdamped)."""
        nu = self.damping_ratio
        return self.natural_frequency * math.sqrt(max(0.0, 1.0 - nu * nu))

    @property
    def critical_damping(self) -> float:
        """Critical damping 2·√(k·I), N·m·s/rad."""
        return 2.0 * math.sqrt(self.k * self.inertia)

    @classmethod
    def from_driveline(cls, driveline: Driveline,
                       operating_twist: np.ndarray | None = None) -> TwoInertia:
        """The equivalent system of a two-inertia driveline (linearised in contact)."""
        if driveline.n != 2:
            raise ConfigError(f"the equivalent two-inertia system needs 2 inertias, the "
                              f"driveline {driveline.name!r} has {driveline.n}; use "
                              "modal_analysis() for longer chains", field="inertias")
        m, c, k = driveline.matrices(operating_twist)
        return cls(i1=float(m[0, 0]), i2=float(m[1, 1]), k=float(k[0, 0]), c=float(c[0, 0]))

    def to_dict(self) -> dict[str, float]:
        """Inputs and derived values (SI units, frequencies in Hz)."""
        return {
            "i1": self.i1, "i2": self.i2, "k": self.k, "c": self.c,
            "inertia": self.inertia, "omega_n": self.omega_n,
            "natural_frequency_hz": self.natural_frequency,
            "damping_ratio": self.damping_ratio,
        }


def equivalent_two_inertia(i1: float, i2: float, k: float, c: float = 0.0) -> TwoInertia:
    """Equivalent SDOF system of two referred inertias on one shaft (eqs. 15-17).

    Parameters
    ----------
    i1, i2 : float
        Referred tractor (engine) and machine inertias, kg·m² (I_e·n_e², I_m·n_m²).
    k : float
        Referred series shaft stiffness, N·m/rad.
    c : float
        Referred series shaft damping, N·m·s/rad.

    Returns
    -------
    TwoInertia
        With ``inertia``, ``omega_n`` (rad/s), ``natural_frequency`` (Hz) and
        ``damping_ratio``.
    """
    for name, v in (("i1", i1), ("i2", i2), ("k", k)):
        if not (v > 0 and math.isfinite(v)):
            raise ConfigError(f"must be positive and finite, found {v}", field=name)
    if not (c >= 0 and math.isfinite(c)):
        raise ConfigError(f"must be ≥ 0 and finite, found {c}", field="c")
    return TwoInertia(float(i1), float(i2), float(k), float(c))


@dataclass(frozen=True)
class ModalResult:
    """Natural frequencies, damping ratios and mode shapes of a linearised driveline.

    Modes are sorted by undamped natural frequency; the rigid-body mode of a free chain is
    not included, so a chain of N free inertias has N − 1 modes.

    Attributes
    ----------
    natural_frequencies : ndarray
        Undamped natural frequencies, Hz (from the undamped problem K·φ = ω²·M·φ).
    damped_natural_frequencies : ndarray
        |ω_n|·√(1 − ν²) of the damped state-space eigenvalues, Hz (0 for an overdamped mode).
    damping_ratios : ndarray
        ν = −Re λ / |λ| of the damped eigenvalues, dimensionless (≥ 1 when overdamped).
    mode_shapes : ndarray
        Undamped mode shapes, one column per mode, angles of each inertia referred to the
        reference shaft, scaled so that the largest |component| is +1.
    modal_masses : ndarray
        φᵀ·M·φ of the scaled shapes, kg·m².
    inertia_names, shaft_names : tuple of str
        Names of the inertias (rows of ``mode_shapes``) and shafts.
    inertias : tuple of float
        Referred inertias, kg·m².
    stiffness, damping : tuple of float
        Referred (tangent) stiffness, N·m/rad, and damping, N·m·s/rad, of each shaft as
        linearised.
    fixed : tuple of str
        Inertias held fixed (prescribed speed); their mode-shape rows are zero.
    """

    natural_frequencies: np.ndarray
    damped_natural_frequencies: np.ndarray
    damping_ratios: np.ndarray
    mode_shapes: np.ndarray
    modal_masses: np.ndarray
    inertia_names: tuple[str, ...]
    shaft_names: tuple[str, ...]
    inertias: tuple[float, ...]
    stiffness: tuple[float, ...]
    damping: tuple[float, ...]
    fixed: tuple[str, ...] = ()

    @property
    def omega_n(self) -> np.ndarray:
        """Undamped natural frequencies, rad/s."""
        return TWO_PI * self.natural_frequencies

    @property
    def n_modes(self) -> int:
        """Number of (flexible) modes."""
        return int(self.natural_frequencies.size)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dictionary (SI units, frequencies in Hz)."""
        return {
            "natural_frequencies_hz": [float(v) for v in self.natural_frequencies],
            "damped_natural_frequencies_hz": [float(v) for v in self.damped_natural_frequencies],
            "damping_ratios": [float(v) for v in self.damping_ratios],
            "mode_shapes": {name: [float(v) for v in self.mode_shapes[i]]
                            for i, name in enumerate(self.inertia_names)},
            "modal_masses": [float(v) for v in self.modal_masses],
            "inertias": dict(zip(self.inertia_names, map(float, self.inertias), strict=True)),
            "stiffness": dict(zip(self.shaft_names, map(float, self.stiffness), strict=True)),
            "damping": dict(zip(self.shaft_names, map(float, self.damping), strict=True)),
            "fixed": list(self.fixed),
        }

    def to_frame(self) -> pd.DataFrame:
        """One row per mode: ``mode``, ``natural_frequency_hz``, ``damped_frequency_hz``,
        ``damping_ratio``, ``modal_mass`` and ``shape_<inertia>``."""
        data: dict[str, object] = {
            "mode": np.arange(1, self.n_modes + 1),
            "natural_frequency_hz": self.natural_frequencies,
            "damped_frequency_hz": self.damped_natural_frequencies,
            "damping_ratio": self.damping_ratios,
            "modal_mass": self.modal_masses,
        }
        for i, name in enumerate(self.inertia_names):
            data[f"shape_{name}"] = self.mode_shapes[i]
        import pandas as pd

        return pd.DataFrame(data)


def _fixed_indices(d: Driveline, fixed: Sequence[int | str]) -> list[int]:
    names = [i.name for i in d.inertias]
    out: list[int] = []
    for f in fixed:
        if isinstance(f, str):
            if f not in names:
                raise ConfigError(f"unknown inertia {f!r}; the driveline has {names}",
                                  field="fixed")
            out.append(names.index(f))
        else:
            if not -d.n <= int(f) < d.n:
                raise ConfigError(f"inertia index {f} out of range for {d.n} inertias",
                                  field="fixed")
            out.append(int(f) % d.n)
    return sorted(set(out))


def _pair_eigenvalues(lam: np.ndarray, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """ω_n (rad/s) and ν of each mode from the 2·n_modes state-space eigenvalues.

    Complex pairs give ω_n = |λ|, ν = −Re λ/|λ|. Real eigenvalues (overdamped modes) are
    paired in sorted order: λa·λb = ω_n², λa + λb = −2·ν·ω_n (exact for one overdamped
    mode; with several, the pairing is the natural one but not unique).
    """
    scale = max(float(np.max(np.abs(lam))), 1e-300)
    is_real = np.abs(lam.imag) <= 1e-9 * scale
    cplx = lam[~is_real & (lam.imag > 0)]
    wn = list(np.abs(cplx))
    nu = list(-cplx.real / np.abs(cplx))
    real = np.sort(lam[is_real].real)
    for a, b in zip(real[0::2], real[1::2], strict=False):
        w = math.sqrt(max(a * b, 0.0))
        wn.append(w)
        nu.append(-(a + b) / (2.0 * w) if w > 0 else math.inf)
    order = np.argsort(wn)
    wn_a, nu_a = np.asarray(wn)[order], np.asarray(nu)[order]
    if wn_a.size != n_modes:
        raise ArithmeticError(f"expected {n_modes} modes from the state-space eigenvalues, "
                              f"found {wn_a.size}")
    return wn_a, nu_a


def modal_analysis(driveline: Driveline, operating_twist: np.ndarray | None = None,
                   fixed: Sequence[int | str] = ()) -> ModalResult:
    """Natural frequencies, damping ratios and mode shapes of the linearised driveline.

    Parameters
    ----------
    driveline : Driveline
        Any chain of N ≥ 2 inertias, referred to its reference shaft.
    operating_twist : ndarray, optional
        Twist of each shaft at the operating point, rad; sets the tangent stiffness of a
        hardening spring (default zero twist).
    fixed : sequence of int or str
        Inertias (index or name) whose speed is prescribed, treated as clamped. Without any,
        the rigid-body mode is removed and N − 1 modes remain; otherwise N − len(fixed).

    Returns
    -------
    ModalResult
        Modes sorted by undamped natural frequency.

    Notes
    -----
    Undamped frequencies and shapes come from the symmetric-definite problem
    ``K·φ = ω²·M·φ`` (:func:`scipy.linalg.eigh`); damped frequencies and damping ratios
    from the eigenvalues of the state matrix ``[[0, I], [−M⁻¹K, −M⁻¹C]]``. Modes of the
    two problems are matched by their order in frequency, which is exact for light or
    proportional damping.
    """
    m, c, k = (np.asarray(a, dtype=float) for a in driveline.matrices(operating_twist))
    n = driveline.n
    diag = np.diag(m)
    if not np.all(np.isfinite(diag)) or np.any(diag <= 0):
        bad = int(np.argmin(diag))
        raise ConfigError(f"referred inertia must be positive, found {diag[bad]} kg·m²",
                          field=f"inertia[{bad}] ({driveline.inertias[bad].name})")
    for j, s in enumerate(driveline.shafts):
        kj, cj = float(k[j, j + 1]), float(c[j, j + 1])
        if not (-kj > 0 and math.isfinite(kj)):
            raise ConfigError(f"stiffness must be positive and finite, found {-kj} N·m/rad",
                              field=f"shaft[{j}] ({s.name}).k")
        if not (-cj >= 0 and math.isfinite(cj)):
            raise ConfigError(f"damping must be ≥ 0, found {-cj} N·m·s/rad",
                              field=f"shaft[{j}] ({s.name}).c")
    fx = _fixed_indices(driveline, fixed)
    free = [i for i in range(n) if i not in fx]
    if not free:
        raise ConfigError("every inertia is fixed: nothing can vibrate", field="fixed")
    # coordinates of the free inertias: θ_free = T·z
    if fx:
        t = np.eye(n)[:, free]
    else:
        ones = np.ones(n)
        t = linalg.null_space((m @ ones)[None, :])  # n × (n − 1), Tᵀ·M·1 = 0
    mr, cr, kr = t.T @ m @ t, t.T @ c @ t, t.T @ k @ t
    nm = mr.shape[0]
    w2, psi = linalg.eigh(kr, mr)
    w2 = np.clip(w2, 0.0, None)
    order = np.argsort(w2)
    w2, psi = w2[order], psi[:, order]
    phi = t @ psi  # n × nm, mass-normalised
    # scale: largest |component| +1
    idx = np.argmax(np.abs(phi), axis=0)
    scale = phi[idx, np.arange(nm)]
    phi = phi / scale
    modal_mass = np.einsum("im,ij,jm->m", phi, m, phi)
    # damped problem
    mrinv = np.linalg.inv(mr)
    a = np.zeros((2 * nm, 2 * nm))
    a[:nm, nm:] = np.eye(nm)
    a[nm:, :nm] = -mrinv @ kr
    a[nm:, nm:] = -mrinv @ cr
    lam = np.linalg.eigvals(a)
    wn_d, nu = _pair_eigenvalues(lam, nm)
    fd = wn_d * np.sqrt(np.clip(1.0 - nu**2, 0.0, None)) / TWO_PI
    return ModalResult(
        natural_frequencies=np.sqrt(w2) / TWO_PI,
        damped_natural_frequencies=fd,
        damping_ratios=nu,
        mode_shapes=phi,
        modal_masses=modal_mass,
        inertia_names=tuple(i.name for i in driveline.inertias),
        shaft_names=tuple(s.name for s in driveline.shafts),
        inertias=tuple(float(v) for v in diag),
        stiffness=tuple(float(-k[j, j + 1]) for j in range(n - 1)),
        damping=tuple(float(-c[j, j + 1]) for j in range(n - 1)),
        fixed=tuple(driveline.inertias[i].name for i in fx),
    )
