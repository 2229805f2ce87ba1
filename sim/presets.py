"""Built-in drivelines, written in the TOML schema of :mod:`sim.config` (no file I/O).

``table1-540``, ``table1-1000``
    Crolla (1978) Table 1: tractor I 1.1 kg·m², p.t.o. shaft k 8000 N·m/rad, c 80 N·m·s/rad,
    engine/p.t.o. ratio 3.52; mower I 11 kg·m², k 8400, c 80, ratio 1.76 at 540 rev/min
    (1.9 and 0.95 at 1000 rev/min). Referred at 540 rev/min: I1 = 13.63, I2 = 34.07 kg·m²,
    k = 4098 N·m/rad, c = 40 N·m·s/rad, f_n = 3.27 Hz, ν = 0.100; at 1000 rev/min
    f_n = 6.05 Hz, ν = 0.186 (MODEL.md section 7).
``mower-fleet``
    The 2.2 m twin-drum mower of the paper's section 2: I2 = 34 kg·m² referred,
    k = 4100 N·m/rad, engine inertia 1.1 kg·m² (mid value of the fleet's 0.5-2) at
    n_e = 3.52, with the fleet ranges in ``[fleet]``.
``front-rear``
    A three-inertia tractor with a front and a rear machine (MODEL.md section 5, Fig. 12).

Every preset carries a default excitation: the governed engine torque (constant) and a
machine load of constant plus sinusoid at the natural frequency (mean 500 N·m, amplitude
100 N·m on the p.t.o. shaft), the paper's eqs. 1-2.
"""

from __future__ import annotations

import tomllib

from sim.config import DrivelineConfig, config_from_dict
from sim.errors import ConfigError

__all__ = ["DrivelineConfig", "config_from_dict", "load_preset", "preset_names",
           "preset_toml", "PRESETS"]

_TABLE1 = """\
name = "{name}"
description = "Crolla (1978) Table 1 tractor and drum mower, {rpm} rev/min p.t.o."
reference = "Crolla, J. agric. Engng Res. 23 (1978) 259-272, Table 1"
speed_rpm = {rpm}
drive = "tractor"
measured_shaft = "pto"

[[inertia]]
name = "tractor"
inertia = 1.1          # kg·m², engine and transmission at engine speed
ratio = {n_e}          # engine speed / p.t.o. speed

[[inertia]]
name = "mower"
inertia = 11.0         # kg·m², drums at drum speed
ratio = {n_m}          # drum speed / p.t.o. speed

[[shaft]]
name = "pto"
form = "physical"
# Table 1 stiffnesses and dampings are already on the p.t.o. shaft (ratio 1):
# tractor side (p.t.o. stub and gearing) and machine side (drive shaft and gearbox).
segments = [
    {{ name = "tractor", k = 8000.0, c = 80.0 }},
    {{ name = "mower", k = 8400.0, c = 80.0 }},
]

# governed engine torque (eq. 1) and machine load T0 + T cos(Ωt) (eq. 2) near resonance
[[excitation]]
type = "constant"
role = "drive"
target = "tractor"
torque = 500.0         # N·m on the p.t.o. shaft

[[excitation]]
type = "harmonic"
role = "load"
target = "mower"
mean = 500.0           # N·m
amplitude = 100.0      # N·m
frequency = {f_n}      # Hz, the linear natural frequency
"""

MOWER_FLEET = """\
name = "mower-fleet"
description = "2.2 m twin-drum mower on a fleet of tractors (Crolla 1978, section 2)"
reference = "Crolla, J. agric. Engng Res. 23 (1978) 259-272, section 2"
speed_rpm = 540
drive = "tractor"
measured_shaft = "pto"

[[inertia]]
name = "tractor"
inertia = 1.1          # kg·m², mid value of the fleet's 0.5-2 kg·m²
ratio = 3.52           # engine speed / p.t.o. speed

[[inertia]]
name = "mower"
inertia = 34.0         # kg·m², given already referred to the p.t.o. shaft
ratio = 1.0

[[shaft]]
name = "pto"
k = 4100.0             # N·m/rad, referred
c = 40.0               # N·m·s/rad (the paper gives none; Table 1's value, ν ≈ 0.1)

[[excitation]]
type = "constant"
role = "drive"
torque = 500.0

[[excitation]]
type = "harmonic"
role = "load"
mean = 500.0
amplitude = 100.0
frequency = 3.27       # Hz, f_n of the mid tractor

[fleet]
description = "f_n = 2.7-4.5 Hz over the engine inertias; 1.9-6.2 Hz with k varying too"
engine = "tractor"
engine_inertia = [0.5, 2.0]    # kg·m², own
engine_ratio = 3.52
shaft = "pto"
k = [2000.0, 8000.0]           # N·m/rad, referred
"""

FRONT_REAR = """\
name = "front-rear"
description = '''Tractor with a front and a rear machine (Crolla 1978, section 5, Fig. 12):
front machine - engine - rear machine. The rear set-up is Table 1's; the front machine is a
front-mounted drum mower (own 6 kg·m² at drum speed) driven through the crankshaft, a front
p.t.o. shaft and the machine's own shaft. The crankshaft is 100 times stiffer than the
driveline (referred k 4.1e5 N·m/rad); its damping is scaled alike so that the series damping
(eq. 6) is set by the p.t.o. shafts.'''
reference = "Crolla, J. agric. Engng Res. 23 (1978) 259-272, section 5"
speed_rpm = 540
drive = "engine"
measured_shaft = "rear"

[[inertia]]
name = "front"
inertia = 6.0          # kg·m², front mower drums at drum speed
ratio = 1.76

[[inertia]]
name = "engine"
inertia = 1.1          # kg·m², at engine speed
ratio = 3.52

[[inertia]]
name = "rear"
inertia = 11.0         # kg·m², rear mower drums (Table 1)
ratio = 1.76

[[shaft]]
name = "front"
segments = [
    { name = "crankshaft", k = 33000.0, c = 650.0, ratio = 3.52 },  # 4.09e5, 8050 referred
    { name = "front-pto", k = 8000.0, c = 80.0 },
    { name = "front-machine", k = 8400.0, c = 80.0 },
]

[[shaft]]
name = "rear"
segments = [
    { name = "rear-pto", k = 8000.0, c = 80.0 },
    { name = "rear-machine", k = 8400.0, c = 80.0 },
]

[[excitation]]
type = "constant"
role = "drive"
target = "engine"
torque = 800.0         # N·m: the sum of the mean loads

[[excitation]]
type = "constant"
role = "load"
target = "front"
torque = 300.0         # N·m

[[excitation]]
type = "harmonic"
role = "load"
target = "rear"
mean = 500.0
amplitude = 100.0
frequency = 2.05       # Hz, the lower natural frequency (the upper one is 4.42 Hz)
"""

#: preset name -> TOML text
PRESETS: dict[str, str] = {
    "table1-540": _TABLE1.format(name="table1-540", rpm=540, n_e=3.52, n_m=1.76, f_n=3.27),
    "table1-1000": _TABLE1.format(name="table1-1000", rpm=1000, n_e=1.9, n_m=0.95,
                                  f_n=6.05),
    "mower-fleet": MOWER_FLEET,
    "front-rear": FRONT_REAR,
}


def preset_names() -> list[str]:
    """Names of the built-in presets."""
    return list(PRESETS)


def preset_toml(name: str) -> str:
    """The TOML text of a preset (a starting point for one's own driveline file).

    Raises
    ------
    ConfigError
        For an unknown name, listing the available ones.
    """
    try:
        return PRESETS[name]
    except KeyError:
        raise ConfigError(f"unknown preset {name!r}; available: "
                          f"{', '.join(preset_names())}", field="preset") from None


def load_preset(name: str) -> DrivelineConfig:
    """A built-in driveline with its default excitation and fleet ranges.

    Parameters
    ----------
    name : str
        One of :func:`preset_names`.

    Returns
    -------
    DrivelineConfig
        With ``source = "preset:<name>"``.
    """
    text = preset_toml(name)
    return config_from_dict(tomllib.loads(text), source=f"preset:{name}")
