"""Every constant of the model, with units, defaults and the values allowed.

This is the one place that knows the thesis's constants (SPEC.md). A config is built from
the defaults below, then a TOML file, then ``key=value`` overrides with dotted keys::

    cfg = load_config("my.toml", {"grid.rings": 20, "conventional.collapse": False})
    cfg.grid.rings, cfg.pan.radius          # attribute access by section
    cfg["pan.radius"]                       # or by dotted key
    print(cfg.to_toml())                    # the effective config, readable by load_config

Anything not allowed raises :class:`chahan.errors.ConfigError` with one line naming the
key, the bad value and what is allowed.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping

import tomli_w

from chahan.errors import ConfigError

__all__ = ["Config", "FIELDS", "load_config", "default_config", "parse_override"]


@dataclass(frozen=True)
class Field:
    """One config key: its default, type, unit, meaning and the range it must lie in."""

    key: str
    default: Any
    kind: type
    unit: str
    doc: str
    low: float | None = None  # inclusive unless low_open
    high: float | None = None
    low_open: bool = False
    choices: tuple[str, ...] | None = None

    def allowed(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        kind = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}[self.kind]
        if self.low is None and self.high is None:
            return kind
        lo = "" if self.low is None else f"{'>' if self.low_open else '>='} {self.low:g}"
        hi = "" if self.high is None else f"<= {self.high:g}"
        return f"{kind} " + " and ".join(p for p in (lo, hi) if p)

    def coerce(self, value: Any) -> Any:
        """The value as this field's type, or ConfigError."""
        bad = ConfigError(f"config key '{self.key}': {value!r} is not allowed; it must be {self.allowed()}")
        if self.kind is bool:
            if not isinstance(value, bool):
                raise bad
            return value
        if self.kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise bad
        elif self.kind is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise bad
            value = float(value)
            if not math.isfinite(value):
                raise bad
        elif self.kind is str:
            if not isinstance(value, str):
                raise bad
            if self.choices is not None and value not in self.choices:
                raise bad
            return value
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            raise bad
        if self.high is not None and value > self.high:
            raise bad
        return value


def _f(key, default, unit, doc, low=None, high=None, low_open=False, kind=None, choices=None) -> Field:
    if kind is None:
        kind = type(default)
    return Field(key, default, kind, unit, doc, low, high, low_open, choices)


# The thesis's constants and ours, grouped by what uses them. Defaults follow SPEC.md's
# calibration (R = 0.12 m, 300 cm^3 of rice, n = 10, dt = 1/60 s) and are explained there.
FIELDS: tuple[Field, ...] = (
    # --- the pan ----------------------------------------------------------------------
    _f("pan.radius", 0.12, "m", "R: radius of the pan bottom", 0.0, 2.0, low_open=True),
    _f("pan.wall_height", 0.05, "m", "Y_S: height of the pan wall above the bottom", 0.0, 1.0, low_open=True),
    _f("pan.height_above_counter", 0.15, "m",
       "height of the pan bottom above the stove/counter plane that spilled rice lands on", 0.0, 10.0, low_open=True),
    _f("pan.shape", "frying", "",
       "the grains model's pan: a frying pan (flat bottom, flared wall, 25 cm across, 4.5 cm deep), a wok "
       "(a partial sphere 34 cm across, 10 cm deep), or the thesis's cylinder of pan.radius and pan.wall_height "
       "(the thesis models always have that one)",
       choices=("frying", "wok", "thesis")),
    _f("pan.thickness", 0.003, "m", "thickness of the grains model's pan metal", 0.0005, 0.02),
    # --- the grid (SPEC 1) ------------------------------------------------------------
    _f("grid.rings", 10, "", "n: concentric rings of the disc mesh; 3n(n+1)+1 vertices. At most what fits in "
       "half this machine's memory at 4 KiB a vertex (about 1000 rings with 24 GiB); more is refused with the "
       "limit", 1, None),
    # --- time and gravity -------------------------------------------------------------
    _f("sim.dt", 1.0 / 60.0, "s", "the model's fixed step; never the render rate", 0.0, 0.1, low_open=True),
    _f("sim.gravity", 9.81, "m/s^2", "g: gravitational acceleration (world -y)", 0.0, 100.0, low_open=True),
    # --- the rice ---------------------------------------------------------------------
    _f("rice.volume", 3.0e-4, "m^3", "initial volume of rice in the pan", 0.0, 1.0, low_open=True),
    _f("rice.density", 800.0, "kg/m^3", "bulk density of fried rice (m = density * V in eq. 7)",
       0.0, 1.0e4, low_open=True),
    _f("rice.mound_radius_fraction", 1.0, "",
       "the rice starts as a paraboloid mound of this radius (fraction of R), settled", 0.05, 1.0),
    _f("rice.mu_static", 0.3, "", "mu: static friction of rice on the pan (eq. 7 threshold tan(beta) >= mu)",
       0.0, 5.0),
    _f("rice.mu_kinetic", 0.25, "", "mu': kinetic friction of rice on the pan (eq. 7); must be <= mu", 0.0, 5.0),
    # --- conventional model (SPEC 2, thesis 2.1) -------------------------------------
    _f("conventional.travel", 0.03, "m", "T_a of eq. (6): travel a of the deformation surface with nothing on the rim",
       0.0, 10.0),
    _f("conventional.travel_stop_fraction", 1.0 / 3.0, "",
       "fraction of the initial volume on the downhill rim band that stops the travel (sets k_a = T_a / (f V0))",
       0.0, 1.0, low_open=True),
    _f("conventional.rim_band_width", 0.018, "m",
       "width of the band along the wall counted as 'the rim' in eq. (6) (each vertex by the share of its cell "
       "inside it), so eq. (6) means the same at every n; 18 mm is the band n = 10 always had",
       0.0, 10.0, low_open=True),
    _f("conventional.downhill_cos", 0.5, "",
       "rim vertices with (P/|P|).S >= this are the downhill rim of eq. (6) (cos(pi/3))", -1.0, 1.0),
    _f("conventional.bump_rate", 40.0, "1/(N m^1.5 s) -> m",
       "T_b of eq. (7) as a rate: b = m g (sin b - mu' cos b) sqrt(V) T_b dt", 0.0, 1.0e6),
    _f("conventional.max_tilt_deg", 80.0, "deg",
       "the apparent-gravity tilt beta is clamped to this: a heightfield cannot hold rice upside down", 0.0, 89.0),
    _f("conventional.collapse", True, "", "slope collapse (SPEC 2 stage 8); false runs the model as printed"),
    _f("conventional.repose_angle_deg", 35.0, "deg", "theta_r: angle of repose of the slope collapse",
       0.0, 89.0, low_open=True),
    _f("conventional.collapse_passes", 64, "",
       "at most this many Jacobi passes of the slope collapse per step (each decided from the heights before it, "
       "so no edge order and no tilt direction is favoured)", 1, 10000),
    _f("conventional.collapse_tolerance", 1.0e-5, "m",
       "the collapse's passes stop after one that moved no vertex's height by more than this, so slopes settle "
       "within the step at every grid spacing (0: always collapse_passes passes)", 0.0, 1.0),
    _f("conventional.collapse_speed", 1.44, "m/s",
       "the fastest an avalanche's front may travel: at most ceil(speed dt / h) passes a step (a pass moves rice "
       "one edge), the same speed at every grid spacing; unbounded, the collapse reshapes a pile under a toss's "
       "passing jerk in one step and the rising surface flings the lumps on it over the wall (0: no bound)",
       0.0, 1000.0),
    _f("conventional.surface", "elliptic-cylinder", "",
       "the deformation surface of eqs. (8)-(10): the thesis's half elliptic cylinder across the whole pan (the rice "
       "moves as a band), or the Funahashi lab's later half-ellipsoid, as wide as the pile (docs/model.md)",
       choices=("elliptic-cylinder", "half-ellipsoid")),
    _f("conventional.ellipsoid_width", 2.0, "",
       "the half-ellipsoid's semi-axis across S, in standard deviations of the rice across S about its centroid",
       0.0, 100.0, low_open=True),
    _f("conventional.negative", False, "",
       "the lab's negative deformation surface: the same surface cut out of the rice, centred on its uphill edge "
       "(where it ends along -S), instead of added at D = G + aS; (2) returns the volume in proportion to height, so "
       "mostly downhill"),
    _f("conventional.min_height", 0.0005, "m",
       "h_min of 2.1.4: a vertex lower than this gives its height to its highest neighbour (if higher than itself; "
       "a lone one's goes to the rest by (2))", 0.0, 1.0),
    _f("conventional.crumb_volume", 2e-6, "m^3",
       "ours: a patch of rice (vertices at least conventional.loose_height deep) apart from the bulk holding at most "
       "this sits on the bare pan and slides downhill "
       "(once the pan is past the friction angle, as (7) tests), a vertex spacing a step, until it meets the bulk; "
       "0 turns it off",
       0.0, 1.0),
    _f("conventional.loose_height", 0.0025, "m",
       "ours: rice thinner than this (a grain's thickness) lies on the bare metal as loose grains, not a layer, "
       "and slides as crumbs do unless it touches the bulk; 0: only crumbs slide", 0.0, 1.0),
    # --- noise interpolation (2.1.4) -------------------------------------------------
    _f("noise.enabled", True, "",
       "noise of 2.1.4 in the conventional model (the proposed models set it themselves)"),
    _f("noise.threshold", 1.3, "",
       "noise condition: rice on the scan line's uphill half (its height integrated along it) above this "
       "multiple of an even layer's", 0.0, 100.0),
    _f("noise.amplitude", 0.0003, "m", "largest random height added to each vertex", 0.0, 1.0),
    _f("noise.seed", 0, "", "seed of the noise generator (reproducible runs)", 0, 2**63 - 1),
    # --- particles of the proposed model (SPEC 3, thesis 2.2) -------------------------
    _f("particles.radius_factor", 0.5, "",
       "r: radius of lump and surface particles as a fraction of the grid spacing h (finer grid, smaller particles)",
       0.05, 2.0),
    _f("particles.stiffness", 20.0, "",
       "k_n = stiffness * m g / r: a particle at rest sinks 1/stiffness of its radius", 1.0, 1.0e5),
    _f("particles.impact_speed", 3.0, "m/s",
       "ours (docs/model.md): a contact that begins closing faster than particles.impact_trigger is stiffer while "
       "it closes, so that a lump (its whole mass, end on) meeting a still particle at this speed overlaps it by "
       "at most particles.impact_overlap radii (3: a 46 cm fall); 0: off, the soft spring alone", 0.0, 100.0),
    _f("particles.impact_overlap", 1.0, "",
       "f: the deepest overlap, in radii, of a lump meeting a still particle at particles.impact_speed "
       "(undamped, from contact)", 0.05, 2.0),
    _f("particles.impact_trigger", 1.0, "m/s",
       "a contact that begins closing faster than this is an impact (stiff until its deepest, then soft); "
       "slower ones, every resting and rolling contact, are the soft spring throughout", 0.0, 100.0),
    _f("particles.shear_stiffness_ratio", 0.25, "", "k_s / k_n of the tangential spring (32)-(34)", 0.0, 10.0),
    _f("particles.damping_ratio", 0.3, "",
       "zeta of the contact dashpot (38)(39): eta = 2 zeta sqrt(k_n m/2)", 0.0, 2.0),
    _f("particles.mu_static", 0.5, "", "mu_s between rice particles (35)", 0.0, 5.0),
    _f("particles.mu_kinetic", 0.4, "", "mu_k between rice particles (35)-(37); must be <= mu_s", 0.0, 5.0),
    # --- proposed model (SPEC 4, thesis 3) ---------------------------------------------
    _f("proposed.conversion_radius", 0.018, "m",
       "r of 3.6-3.10: scan-line spacing 2r (41), extraction (42), return (46) and display (48) radius",
       0.0, 1.0, low_open=True),
    _f("proposed.lump_volume_max", 6.0e-6, "m^3", "V_max of eq. (42): the most one extraction may take",
       0.0, 1.0, low_open=True),
    _f("proposed.lump_particles", 2, "", "particles per lump (the thesis: a rectangle of 2)", 1, 8),
    _f("proposed.max_lumps", 100, "", "N_max: lumps alive at once, in the pan or in the air (one at rest on the "
       "counter holds no place)", 0, 100000),
    _f("proposed.max_tag", 10, "", "T_tag of 3.6.2: the largest tag", 1, 10000),
    _f("proposed.residual_tag", 5, "",
       "t of 3.8: lumps with tag >= t are never returned to the grid (material for spills); 0 < t < T_tag", 1, 10000),
    _f("proposed.quiet_steps", 30, "",
       "n of 3.8: noise condition after this many steps without it resets every tag to 0", 1, 100000),
    _f("proposed.inner_radius_fraction", 0.9, "",
       "R' / R: lumps within R' follow the bulk (43); beyond it and above Y_S they spill (44)", 0.0, 1.0,
       low_open=True),
    _f("proposed.drift_gain", 60.0, "1/s", "T_v of eq. (43): inner lumps move with the base centroid's velocity",
       0.0, 1.0e4),
    _f("proposed.contact_cos", 0.5, "",
       "U of eq. (47): surface particles with (P/|P|).S >= U take part in contacts (cos(pi/3))", -1.0, 1.0),
    _f("proposed.surface_near_lumps", True, "",
       "ours: the surface particles near a lump take part in its contacts whatever (47) says (false: (47) "
       "alone, which drops lumps cut on the uphill side through the rice)"),
    _f("proposed.stop_speed", 0.02, "m/s",
       "the rice has arrived (3.8 Decision) when the base centroid is slower than this...", 0.0, 10.0),
    _f("proposed.stop_steps", 10, "", "...for this many steps in a row", 1, 100000),
    _f("proposed.overflow", True, "",
       "the second spawn condition the thesis asks for (5): rice above the wall on the downhill rim band flows "
       "over it, as over a weir, and leaves the pan as lumps"),
    _f("proposed.overflow_coefficient", (2.0 / 3.0) ** 1.5, "",
       "c_w of the overflow's flux per unit length of rim q = c_w sqrt(g_y) H^(3/2), H the rice's height above "
       "the wall, g_y the apparent gravity along the pan's normal ((2/3)^(3/2): the broad-crested weir's)",
       0.0, 100.0),
    _f("proposed.overflow_lumps_per_step", 3, "",
       "at most this many lumps carry a step's overflow away (fewer when it holds less than V_max each)", 0, 1000),
    _f("proposed.toss", True, "",
       "the pan throws the rice (ours, issue 20): where the pan accelerates away from it faster than gravity "
       "presses it on, the rice leaves as lumps flying in the world frame and lands in the pan or outside it"),
    _f("proposed.toss_lumps_per_step", 24, "", "at most this many lumps thrown a step (the rest stays in the grid)",
       0, 100000),
    _f("proposed.counter_half_size", 0.6, "m", "half the side of the square counter plane spilled rice lands on",
       0.0, 100.0, low_open=True),
    _f("proposed.landed_lifetime", 2.0, "s",
       "a spilled lump resting on the counter this long leaves the simulation (its rice stays drawn)", 0.0, 1.0e4),
    # --- the grains model (issue 19; docs/grains.md) ---------------------------------
    _f("grains.length", 0.005, "m", "length of a cooked short grain (two spheres of the width, end to end)",
       0.001, 0.05),
    _f("grains.width", 0.0025, "m", "width of a grain: the diameter of its spheres; must be <= grains.length",
       0.0005, 0.05),
    _f("grains.packing", 0.6, "", "packing fraction of the portion: grains = volume * packing / grain volume",
       0.1, 0.74),
    _f("grains.mu_static", 0.5, "", "static friction of rice on rice (grain on grain)", 0.0, 5.0),
    _f("grains.mu_kinetic", 0.4, "", "kinetic friction of rice on rice; must be <= grains.mu_static "
       "(grain on pan: rice.mu_static, rice.mu_kinetic)", 0.0, 5.0),
    _f("grains.substeps", 2, "", "solver sub-steps a model step (position-based dynamics)", 1, 64),
    _f("grains.iterations", 8, "", "Gauss-Seidel passes of the contacts a sub-step", 1, 64),
    _f("grains.seed", 0, "", "seed of the grains' initial placement (reproducible runs)", 0, 2**63 - 1),
    # --- the toss scenario (issue 20; docs/toss.md, chahan.toss) ------------------------
    _f("toss.frequency", 2.7, "Hz", "tosses a second (Ko & Hu 2020: 2.7 +- 0.3 Hz over 276 chefs' tosses)",
       0.2, 10.0),
    _f("toss.translation", 0.03, "m", "amplitude of the slide along the pan's axis (forward and back); ours, "
       "for a 25 cm pan (Ko & Hu give no length)", 0.0, 0.2),
    _f("toss.rotation_deg", 11.5, "deg", "amplitude of the see-saw pitch that throws the rice (Ko & Hu's "
       "model as reported: about 0.2 rad, unverified)", 0.0, 45.0),
    _f("toss.tilt_deg", 0.0, "deg", "mean pitch of the pan during the toss (> 0: handle side lower)", -30.0, 30.0),
    _f("toss.phase_lag_deg", 90.0, "deg", "the rotation lags the translation by this (Ko & Hu's model as "
       "reported: about 1 rad, unverified; 90 measured to spill 30x less and toss 4x more, docs/toss.md)",
       -360.0, 360.0),
    _f("toss.pivot", 0.09, "m", "the see-saw's pivot on the pan's axis from the bottom centre (> 0: handle "
       "side, where the pan rests on the hob's near edge)", -0.3, 0.3),
    _f("toss.count", 20, "", "tosses in the toss scenario (0.5 s still before, 1 s after to catch)", 2, 10000),
    # --- heat, water and browning (issue 23; docs/heat.md, chahan.grains.heat) -----------
    _f("heat.pan_temperature", 220.0, "C", "the pan's cooking surface (a home gas burner can take a wok past "
       "400 C)", 20.0, 500.0),
    _f("heat.air_temperature", 25.0, "C", "the kitchen's air", -20.0, 60.0),
    _f("heat.initial_temperature", 20.0, "C", "the rice going in (day-old rice at room temperature)", -20.0, 100.0),
    _f("heat.initial_moisture", 0.60, "kg/kg", "water in a cooked grain, of its mass (wet basis; ours, cooked "
       "rice is about 60-70 % water)", 0.0, 0.9),
    _f("heat.bound_moisture", 0.45, "kg/kg", "water a grain keeps; above it the water is free and holds the grain "
       "at 100 C while it boils off (ours); must be <= heat.initial_moisture", 0.0, 0.9),
    _f("heat.specific_heat", 3080.0, "J/(kg K)", "of a cooked grain: Yamada 1984's C = 0.00801 W + 0.255 cal/(g C) "
       "at W = 60 % (measured at 9-16 %: extrapolated)", 500.0, 5000.0, low_open=True),
    _f("heat.pan_coefficient", 300.0, "W/(m^2 K)", "heat transfer from the oiled metal into a grain touching it "
       "(hundreds: deep frying measures 300-600, Hubbard & Farkas 1999)", 0.0, 5000.0),
    _f("heat.air_coefficient", 25.0, "W/(m^2 K)", "heat loss of a grain's open surface to the air (still air ~20, "
       "20-50 moving)", 0.0, 500.0),
    _f("heat.bed_conductivity", 0.1, "W/(m K)", "conductivity of a bed of rice, which sets a contact's conductance "
       "(k * grain width; ours, no source found: 0.05-0.3)", 0.0, 5.0),
    _f("heat.browning_time", 60.0, "s", "Maillard browning from pale to dark at 160 C, twice as fast every 10 C "
       "hotter, none below 140 C (ours: browning is fast at 140-165 C)", 1.0, 1.0e5),
    _f("heat.burn_temperature", 190.0, "C", "a grain above this is burning", 100.0, 500.0),
    _f("heat.burn_time", 5.0, "s", "a grain is burnt after this long above heat.burn_temperature (ours)",
       0.0, 1.0e4, low_open=True),
    # --- metrics ---------------------------------------------------------------------------
    _f("metrics.warp_distance", 0.025, "m",
       "warp metric: rice appearing farther than this from all rice of the step before is 'warped'",
       0.0, 10.0, low_open=True),
    _f("metrics.occupied_height", 0.00025, "m", "a vertex holds rice for the warp metric when higher than this",
       0.0, 1.0),
)

_BY_KEY: dict[str, Field] = {f.key: f for f in FIELDS}
SECTIONS: tuple[str, ...] = tuple(dict.fromkeys(f.key.split(".")[0] for f in FIELDS))

# Rough bytes of memory one grid vertex costs across grid, model, surface particles and
# the renderer's buffers; used only to refuse sizes the machine cannot hold.
_BYTES_PER_VERTEX = 4096


class _Section:
    """Read-only attribute view of one config section."""

    __slots__ = ("_name", "_values")

    def __init__(self, name: str, values: dict[str, Any]):
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_values", values)

    def __getattr__(self, item: str) -> Any:
        try:
            return self._values[item]
        except KeyError:
            raise AttributeError(f"config section '{self._name}' has no key '{item}'") from None

    def __setattr__(self, key, value):
        raise AttributeError("a Config is read-only; use Config.replace()")

    def __repr__(self) -> str:
        return f"<{self._name} {self._values}>"


class Config:
    """An effective, validated configuration (read-only). Build it with :func:`load_config`."""

    def __init__(self, values: Mapping[str, Any]):
        self._values = dict(values)
        self._sections = {
            s: _Section(s, {k.split(".", 1)[1]: v for k, v in self._values.items() if k.split(".")[0] == s})
            for s in SECTIONS
        }

    def __getattr__(self, item: str) -> _Section:
        sections = self.__dict__.get("_sections", {})
        if item in sections:
            return sections[item]
        raise AttributeError(f"config has no section '{item}'")

    def __getitem__(self, key: str) -> Any:
        return self._values[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __eq__(self, other) -> bool:
        return isinstance(other, Config) and other._values == self._values

    def flat(self) -> dict[str, Any]:
        """All keys, dotted, with their values."""
        return dict(self._values)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Nested {section: {key: value}} (what the JSON report and TOML hold)."""
        out: dict[str, dict[str, Any]] = {}
        for key, value in self._values.items():
            section, name = key.split(".", 1)
            out.setdefault(section, {})[name] = value
        return out

    def to_toml(self) -> str:
        """The effective config as TOML, with each key's unit and meaning as a comment."""
        lines = ["# chahan effective configuration; read it back with --config FILE"]
        for section, values in self.to_dict().items():
            lines.append("")
            lines.append(f"[{section}]")
            for name, value in values.items():
                field = _BY_KEY[f"{section}.{name}"]
                unit = f" [{field.unit}]" if field.unit else ""
                lines.append(f"# {field.doc}{unit}")
                lines.append(tomli_w.dumps({name: value}).strip())
        return "\n".join(lines) + "\n"

    def replace(self, overrides: Mapping[str, Any]) -> "Config":
        """A new config with these dotted keys changed (validated like any other source)."""
        return _build(self._values, [("override", overrides)])

    @property
    def vertex_count(self) -> int:
        n = self._values["grid.rings"]
        return 3 * n * (n + 1) + 1


def default_config() -> Config:
    return Config({f.key: f.default for f in FIELDS})


def _flatten(table: Mapping[str, Any], where: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for section, body in table.items():
        if section not in SECTIONS:
            raise ConfigError(f"{where}: unknown config section '[{section}]'; sections are: {', '.join(SECTIONS)}")
        if not isinstance(body, dict):
            raise ConfigError(f"{where}: '{section}' must be a table [{section}], not {body!r}")
        for name, value in body.items():
            out[f"{section}.{name}"] = value
    return out


def _machine_memory_bytes() -> int:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 8 * 2**30


def max_rings_for_memory() -> int:
    """The most rings whose grid fits in half of this machine's memory."""
    budget = _machine_memory_bytes() // 2
    vertices = budget // _BYTES_PER_VERTEX
    return max(1, int((math.sqrt(9 + 12 * (vertices - 1)) - 3) / 6))


def _build(base: Mapping[str, Any], sources: list[tuple[str, Mapping[str, Any]]]) -> Config:
    values = dict(base)
    for where, mapping in sources:
        for key, value in mapping.items():
            field = _BY_KEY.get(key)
            if field is None:
                section = key.split(".")[0]
                known = [f.key for f in FIELDS if f.key.startswith(section + ".")] or list(_BY_KEY)
                raise ConfigError(f"{where}: unknown config key '{key}'; known keys here: {', '.join(known)}")
            try:
                values[key] = field.coerce(value)
            except ConfigError as err:
                raise ConfigError(f"{where}: {err}") from None
    _check_together(values)
    return Config(values)


def _check_together(values: Mapping[str, Any]) -> None:
    """Constraints that tie keys together, and the machine's memory."""
    for section in ("rice", "particles", "grains"):
        kinetic, static = values[f"{section}.mu_kinetic"], values[f"{section}.mu_static"]
        if kinetic > static:
            raise ConfigError(
                f"config key '{section}.mu_kinetic': {kinetic!r} is not allowed; "
                f"kinetic friction must be <= {section}.mu_static ({static!r})"
            )
    if values["grains.width"] > values["grains.length"]:
        raise ConfigError(
            f"config key 'grains.width': {values['grains.width']!r} is not allowed; "
            f"it must be <= grains.length ({values['grains.length']!r})"
        )
    if values["heat.bound_moisture"] > values["heat.initial_moisture"]:
        raise ConfigError(
            f"config key 'heat.bound_moisture': {values['heat.bound_moisture']!r} is not allowed; "
            f"it must be <= heat.initial_moisture ({values['heat.initial_moisture']!r})"
        )
    if values["proposed.residual_tag"] >= values["proposed.max_tag"]:
        raise ConfigError(
            f"config key 'proposed.residual_tag': {values['proposed.residual_tag']!r} is not allowed; "
            f"it must be below proposed.max_tag ({values['proposed.max_tag']!r}): 0 < t < T_tag"
        )
    limit = max_rings_for_memory()
    if values["grid.rings"] > limit:
        raise ConfigError(
            f"config key 'grid.rings': {values['grid.rings']!r} would need more memory than this machine has; "
            f"it must be an integer from 1 to {limit}"
        )


def parse_override(text: str) -> tuple[str, Any]:
    """``'grid.rings=20'`` -> ``('grid.rings', 20)``; the value is read as TOML, else as a string."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: expected KEY=VALUE with a dotted key, e.g. grid.rings=20")
    key, raw = text.split("=", 1)
    key, raw = key.strip(), raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def load_config(path: str | os.PathLike | None = None, overrides: Mapping[str, Any] | None = None) -> Config:
    """Defaults, then the TOML file at ``path``, then ``overrides`` (dotted keys).

    Raises ConfigError (one line naming the file or key) for anything not allowed.
    """
    sources: list[tuple[str, Mapping[str, Any]]] = []
    if path is not None:
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise ConfigError(f"config file '{p}' does not exist") from None
        except (OSError, UnicodeDecodeError) as err:
            raise ConfigError(f"config file '{p}' cannot be read: {err}") from None
        try:
            table = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise ConfigError(f"config file '{p}' is not valid TOML: {err}") from None
        sources.append((f"config file '{p}'", _flatten(table, f"config file '{p}'")))
    if overrides:
        sources.append(("--set", dict(overrides)))
    return _build(default_config().flat(), sources)


def config_from_toml(text: str, where: str) -> Config:
    """The config written by :meth:`Config.to_toml` (a state file's), checked as a file is;
    ``where`` names it in the one-line error."""
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{where}: its config is not valid TOML: {err}") from None
    return _build(default_config().flat(), [(where, _flatten(table, where))])


def field(key: str) -> Field:
    """The definition of one dotted key."""
    return _BY_KEY[key]


def describe() -> list[tuple[str, Any, str, str, str]]:
    """(key, default, unit, allowed, meaning) for every key: the config reference table."""
    return [(f.key, f.default, f.unit, f.allowed(), f.doc) for f in FIELDS]

