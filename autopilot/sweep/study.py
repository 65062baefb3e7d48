"""A study file: what varies, how it is sampled, which scenario, which metrics.

:func:`load_study` reads a TOML or YAML file and checks all of it before any flight: an
unknown key, a value of the wrong type, a range that leaves what the quantity allows, a
window that can close before it opens or a metric that does not exist is a
:class:`StudyError` naming the file, the line and the key. :meth:`Study.conditions` then
draws the conditions (a grid, or random or Latin-hypercube samples from the seed) and
:meth:`Study.flights` pairs each condition with every controller.

Layout (TOML; YAML has the same keys)::

    [study]
    name = "wind-and-mass"            # default: the file's name
    scenario = "wind"                 # helix | wind | letters | agile
    sampling = "random"               # grid | random | latin
    samples = 500                     # conditions (random, latin); flights = samples × controllers
    seed = 1
    metrics = ["mean_error", "wind_peak_error"]

    [vary]
    controller = ["pd", "lqr", "lqi"] # each condition by each of them (default: every registered one)
    wind_force = { min = 0.0, max = 4.0 }          # uniform (random), or with steps = N (grid)
    wind_direction = { values = [0, 90, 180, 270] }
    mass_scale = 1.1                               # fixed
"""

from __future__ import annotations

import difflib
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim_bridge.figures import WORLDS
from sim_bridge.world import preset

from ..controllers import controller_names
from ..params import BY_NAME
from ..scenarios import SCENARIOS, make_scenario
from .metrics import METRICS, NEEDS_CORNERS, NEEDS_WIND
from .quantities import QUANTITIES, WORLD_FIGURES
from .sourcemap import line_of, toml_lines, yaml_lines

SAMPLINGS = ("grid", "random", "latin")
MAX_FLIGHTS = 1_000_000
DEFAULT_METRICS = ("mean_error", "max_error")
DEFAULT_FAILURE_ERROR = 5.0  # m: a flight farther than this from its path has lost it

# [study] keys: name → (expected type(s), what it is).
STUDY_KEYS = {
    "name": (str, "the study's name (default: the file's name)"),
    "description": (str, "free text"),
    "scenario": (str, "the scenario flown: " + ", ".join(SCENARIOS)),
    "world": (str, "the simulated world: paper (default: ideal, truth) or typical (sensors, EKF, motor lag)"),
    "duration": (float, "s, flight length (default: the scenario's)"),
    "dt": (float, "s, simulation step (default 0.005, the paper's)"),
    "sampling": (str, "grid (every combination), random (uniform, from the seed) or latin (Latin hypercube)"),
    "samples": (int, "number of conditions for random and latin sampling"),
    "seed": (int, "seed of the random and latin sampling (default 0)"),
    "metrics": (list, "metric names (default: mean_error, max_error)"),
    "failure_error": (
        float,
        f"m, a flight whose tracking error exceeds it after the start transient has failed "
        f"(default {DEFAULT_FAILURE_ERROR:g})",
    ),
}
RANGE_KEYS = ("min", "max", "steps", "values")


class StudyError(ValueError):
    """A bad study file: the message names the file, the line and the key."""


@dataclass(frozen=True)
class Axis:
    """One varied (or fixed) quantity: ``kind`` is 'fixed', 'values' or 'range'."""

    name: str
    kind: str
    values: tuple  # fixed: (v,); values: the list; range: (min, max)
    steps: int | None = None

    def grid(self) -> np.ndarray:
        if self.kind == "range":
            lo, hi = self.values
            return np.linspace(lo, hi, self.steps) if self.steps else np.array([lo])
        return np.array(self.values, dtype=float)

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Map uniform numbers in [0, 1) to this axis's values."""
        if self.kind == "range":
            lo, hi = self.values
            return lo + u * (hi - lo)
        vals = np.array(self.values, dtype=float)
        return vals[np.minimum((u * len(vals)).astype(np.int64), len(vals) - 1)]

    @property
    def count(self) -> int:
        """How many values the axis gives on a grid."""
        return (self.steps or 1) if self.kind == "range" else len(self.values)

    @property
    def extremes(self) -> tuple[float, float]:
        return float(min(self.values)), float(max(self.values))


@dataclass
class Study:
    name: str
    source: str
    text: str
    scenario: str
    duration: float
    dt: float
    sampling: str
    samples: int | None
    seed: int
    metrics: tuple
    failure_error: float
    controllers: tuple
    axes: list  # the [vary] entries in the file's order (controller excluded)
    defaults: dict = field(default_factory=dict)  # every quantity's value when not varied
    description: str = ""
    world: str = "paper"

    @property
    def varied(self) -> list[str]:
        """Names of the quantities that take more than one value."""
        return [a.name for a in self.axes if a.kind != "fixed" and a.extremes[0] != a.extremes[1]]

    @property
    def n_conditions(self) -> int:
        if self.sampling == "grid":  # Python integers: a large grid must not wrap around
            return math.prod(a.count for a in self.axes)
        return int(self.samples)

    @property
    def n_flights(self) -> int:
        return self.n_conditions * len(self.controllers)

    def conditions(self) -> dict[str, np.ndarray]:
        """Every quantity's value in each condition: name → array (n_conditions,).

        Grid: the first [vary] entry varies slowest. Random: one uniform draw per entry in
        the file's order from ``numpy.random.default_rng(seed)``. Latin: scipy's Latin
        hypercube from the same seed. The same file and seed give the same conditions.
        """
        n = self.n_conditions
        out = {name: np.full(n, float(value)) for name, value in self.defaults.items()}
        if not self.axes:
            return out
        if self.sampling == "grid":
            combos = np.array(list(itertools.product(*(a.grid() for a in self.axes))), dtype=float)
            for j, axis in enumerate(self.axes):
                out[axis.name] = combos[:, j]
            return out
        rng = np.random.default_rng(self.seed)
        drawn = [a for a in self.axes if a.kind != "fixed"]
        if self.sampling == "latin" and drawn:
            from scipy.stats import qmc

            units = qmc.LatinHypercube(d=len(drawn), seed=rng).random(n).T
        else:
            units = [rng.random(n) for _ in drawn]
        for axis in self.axes:
            if axis.kind == "fixed":
                out[axis.name] = np.full(n, float(axis.values[0]))
        for axis, u in zip(drawn, units, strict=True):
            out[axis.name] = axis.from_unit(np.asarray(u))
        return out

    def flights(self) -> list[tuple]:
        """(flight, condition, controller, values in QUANTITIES order) for every flight."""
        cond = self.conditions()
        names = list(QUANTITIES)
        rows = []
        for i in range(self.n_conditions):
            values = tuple(float(cond[q][i]) for q in names)
            for j, ctl in enumerate(self.controllers):
                rows.append((i * len(self.controllers) + j, i, ctl, values))
        return rows

    def spec(self) -> dict:
        """What a worker needs to fly this study's flights (plain, picklable)."""
        return {
            "scenario": self.scenario,
            "duration": self.duration,
            "dt": self.dt,
            "metrics": list(self.metrics),
            "failure_error": self.failure_error,
            "world": self.world,
        }

    def describe(self) -> dict:
        return {
            "name": self.name,
            "source": self.source,
            "scenario": self.scenario,
            "duration_s": self.duration,
            "dt_s": self.dt,
            "sampling": self.sampling,
            "samples": self.samples,
            "seed": self.seed,
            "controllers": list(self.controllers),
            "metrics": list(self.metrics),
            "failure_error_m": self.failure_error,
            "varied": self.varied,
            "conditions": self.n_conditions,
            "flights": self.n_flights,
        }


class _Checker:
    """Raises StudyError with the file, line and key of a problem."""

    def __init__(self, source: str, lines: dict) -> None:
        self.source, self.lines = source, lines

    def fail(self, path: tuple, message: str):
        line = line_of(self.lines, path)
        where = f"{self.source}:{line}" if line else self.source
        raise StudyError(f"{where}: {'.'.join(path)}: {message}")

    def unknown(self, path: tuple, known) -> None:
        near = difflib.get_close_matches(path[-1], list(known), n=1)
        hint = f"did you mean {near[0]!r}? " if near else ""
        self.fail(path, f"unknown key; {hint}known: {', '.join(known)}")

    def number(self, path: tuple, value, integer: bool = False) -> float:
        ok = isinstance(value, int) if integer else isinstance(value, (int, float))
        if isinstance(value, bool) or not ok:
            self.fail(path, f"must be {'an integer' if integer else 'a number'}, got {value!r}")
        try:
            finite = math.isfinite(value)
        except OverflowError:  # an integer beyond any float
            finite = False
        if not finite:
            self.fail(path, f"must be a finite number of sensible size, got {str(value)[:20]}")
        return value if integer else float(value)


def _parse(path: Path, text: str) -> tuple[dict, dict]:
    suffix = path.suffix.lower()
    if suffix == ".toml":
        try:
            import tomllib
        except ModuleNotFoundError:  # Python 3.10
            import tomli as tomllib
        try:
            return tomllib.loads(text), toml_lines(text)
        except tomllib.TOMLDecodeError as exc:
            msg = str(exc)
            import re

            m = re.search(r"line (\d+)", msg)
            where = f"{path}:{m.group(1)}" if m else str(path)
            raise StudyError(f"{where}: TOML syntax error: {msg}") from None
    if suffix in (".yaml", ".yml"):
        from ..extras import need

        yaml = need("yaml", "a YAML study file", "write it as TOML")
        try:
            data = yaml.load(text, Loader=_yaml_loader())
        except _DuplicateKey as exc:
            raise StudyError(f"{path}:{exc.line}: {exc.key}: given twice") from None
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f"{path}:{mark.line + 1}" if mark else str(path)
            raise StudyError(f"{where}: YAML syntax error: {exc}") from None
        return ({} if data is None else data), yaml_lines(text)
    raise StudyError(f"{path}: a study file must end in .toml, .yaml or .yml")


class _DuplicateKey(Exception):
    def __init__(self, key: str, line: int) -> None:
        super().__init__(key)
        self.key, self.line = key, line


def _yaml_loader():
    """PyYAML's safe loader, refusing a key given twice (as TOML does) and reading 1e-3 as a number
    (YAML 1.1, which PyYAML follows, wants 1.0e-3)."""
    import re

    import yaml

    class Loader(yaml.SafeLoader):
        pass

    def mapping(loader, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = loader.construct_object(key_node, deep=deep)
            if key in seen:
                raise _DuplicateKey(str(key), key_node.start_mark.line + 1)
            seen.add(key)
        return loader.construct_mapping(node, deep=deep)

    Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, mapping)
    Loader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
        list("-+0123456789"),
    )
    return Loader


def load_study(path) -> Study:
    """Read and check a study file (see the module docstring); raises StudyError."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise StudyError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise StudyError(f"{path}: cannot read the study file: {exc.strerror or exc}") from None
    data, lines = _parse(path, text)
    return check_study(data, lines, str(path), text)


def check_study(data, lines: dict, source: str, text: str = "") -> Study:
    """Build a Study from parsed data, checking every key (see :func:`load_study`)."""
    ck = _Checker(source, lines)
    if not isinstance(data, dict):
        ck.fail(("study",), "the file must hold the tables [study] and [vary]")
    for key in data:
        if key not in ("study", "vary"):
            ck.unknown((str(key),), ("study", "vary"))
    st = data.get("study")
    if not isinstance(st, dict):
        ck.fail(("study",), "missing table [study] (it needs at least scenario = ...)")
    vary = data.get("vary") or {}  # an empty YAML mapping reads as None
    if not isinstance(vary, dict):
        ck.fail(("vary",), "must be a table of quantities")

    for key, value in st.items():
        if key not in STUDY_KEYS:
            ck.unknown(("study", str(key)), STUDY_KEYS)
        kind = STUDY_KEYS[key][0]
        if kind is str and not isinstance(value, str):
            ck.fail(("study", key), f"must be a string, got {value!r}")
        if kind is list and not (isinstance(value, list) and value and all(isinstance(v, str) for v in value)):
            ck.fail(("study", key), f"must be a non-empty list of names, got {value!r}")
        if kind in (int, float):
            ck.number(("study", key), value, integer=kind is int)

    if "scenario" not in st:
        ck.fail(("study",), f"missing key scenario (one of {', '.join(SCENARIOS)})")
    scenario_name = st["scenario"].lower()
    if scenario_name not in SCENARIOS:
        ck.fail(("study", "scenario"), f"unknown scenario {st['scenario']!r}; known: {', '.join(SCENARIOS)}")
    sc = make_scenario(scenario_name)

    duration = float(st.get("duration", sc.duration))
    if not 0.0 < duration <= 3600.0:
        ck.fail(("study", "duration"), f"{duration:g} s: must be in (0, 3600] s")
    dt = float(st.get("dt", 0.005))
    if not 1e-4 <= dt <= 0.02:
        ck.fail(("study", "dt"), f"{dt:g} s: must be in [0.0001, 0.02] s")
    if round(duration / dt) < 1:
        ck.fail(("study", "duration"), f"{duration:g} s is shorter than one step of {dt:g} s")

    samples = st.get("samples")
    sampling = st.get("sampling", "grid" if samples is None else "random").lower()
    if sampling not in SAMPLINGS:
        ck.fail(("study", "sampling"), f"unknown sampling {sampling!r}; known: {', '.join(SAMPLINGS)}")
    if sampling == "grid" and samples is not None:
        ck.fail(("study", "samples"), "applies to random and latin sampling; a grid flies every combination")
    if sampling != "grid":
        if samples is None:
            ck.fail(("study", "sampling"), f"{sampling} sampling needs samples = N (the number of conditions)")
        if samples < 1:
            ck.fail(("study", "samples"), f"{samples}: must be ≥ 1")
    seed = st.get("seed", 0)
    if seed < 0:
        ck.fail(("study", "seed"), f"{seed}: must be ≥ 0")
    failure_error = float(st.get("failure_error", DEFAULT_FAILURE_ERROR))
    if failure_error <= 0:
        ck.fail(("study", "failure_error"), f"{failure_error:g} m: must be > 0")

    controllers = _controllers(ck, vary.get("controller", controller_names()))
    axes = [_axis(ck, str(name), spec, sampling) for name, spec in vary.items() if name != "controller"]
    by_name = {a.name: a for a in axes}

    world = st.get("world", "paper").lower()
    if world not in WORLDS:
        ck.fail(("study", "world"), f"unknown world {st['world']!r}; known: {', '.join(WORLDS)}")
    defaults = {name: 0.0 for name in QUANTITIES}
    defaults.update({n: 1.0 for n in QUANTITIES if n.endswith("_scale")})
    figures = preset(world)
    defaults.update({q: float(figures[f]) for q, f in WORLD_FIGURES.items()})
    defaults["wind_end"] = duration  # (with a scenario's window: that window, within the flight)
    tilt = sc.max_tilt if sc.max_tilt is not None else float(BY_NAME["CTL_MAX_TILT"].default)
    defaults["max_tilt"] = math.degrees(tilt)  # the vehicle's CTL_MAX_TILT, or the scenario's (agile)
    if sc.wind_window is not None:
        vec = sc.disturbance.vector
        defaults["wind_force"] = float(np.linalg.norm(vec))
        defaults["wind_direction"] = math.degrees(math.atan2(vec[1], vec[0]))
        defaults["wind_elevation"] = math.degrees(math.atan2(vec[2], math.hypot(vec[0], vec[1])))
        defaults["wind_start"], defaults["wind_end"] = sc.wind_window[0], min(sc.wind_window[1], duration)

    def extremes(name):
        return by_name[name].extremes if name in by_name else (defaults[name], defaults[name])

    def where(name):
        return ("vary", name) if name in by_name else ("study", "scenario")

    if extremes("wind_end")[0] <= extremes("wind_start")[1]:
        ck.fail(
            where("wind_end") if "wind_end" in by_name else where("wind_start"),
            f"the force's window can close before it opens: wind_start up to {extremes('wind_start')[1]:g} s, "
            f"wind_end from {extremes('wind_end')[0]:g} s",
        )
    if extremes("wind_start")[1] >= duration:
        ck.fail(
            where("wind_start") if "wind_start" in by_name else ("study", "duration"),
            f"the force would start at {extremes('wind_start')[1]:g} s, at or after the end of the flight "
            f"({duration:g} s)",
        )
    if "mass_scale" in by_name:
        from sim_bridge.vehicle import VehicleParams

        nominal, top = VehicleParams(), extremes("mass_scale")[1]
        if top >= nominal.thrust_to_weight:
            ck.fail(
                ("vary", "mass_scale"),
                f"up to {top:g}: the rotors cannot lift {top:g}× the mass (they lift at most "
                f"{nominal.thrust_to_weight:.2f}× the nominal {nominal.mass:g} kg)",
            )
    z0 = float(sc.trajectory.sample(0.0)[2])
    if "offset_z" in by_name and z0 + extremes("offset_z")[0] < 0.0:
        ck.fail(
            ("vary", "offset_z"),
            f"down to {extremes('offset_z')[0]:g} m would start below the ground (the start is {z0:g} m up)",
        )

    if "wind_end" in by_name and extremes("wind_end")[1] > duration:
        ck.fail(
            ("vary", "wind_end"),
            f"up to {extremes('wind_end')[1]:g} s, after the end of the flight ({duration:g} s)",
        )
    has_wind = extremes("wind_force")[1] > 0.0
    for name in ("wind_direction", "wind_elevation", "wind_start", "wind_end"):
        if name in by_name and not has_wind:
            ck.fail(
                ("vary", name),
                "sets the force, but the force is 0 N in every flight: set wind_force (or use scenario 'wind')",
            )

    _check_designs(ck, controllers, axes, defaults)

    metrics = tuple(st.get("metrics", DEFAULT_METRICS))
    for name in metrics:
        if name not in METRICS:
            near = difflib.get_close_matches(name, list(METRICS), n=1)
            hint = f"did you mean {near[0]!r}? " if near else ""
            ck.fail(("study", "metrics"), f"unknown metric {name!r}; {hint}known: {', '.join(METRICS)}")
        needs = METRICS[name].needs
        if needs == NEEDS_WIND and not has_wind:
            ck.fail(("study", "metrics"), f"metric {name!r} needs a force: use scenario 'wind' or vary wind_force")
        if needs == NEEDS_CORNERS and not len(sc.trajectory.corners):
            ck.fail(("study", "metrics"), f"metric {name!r} needs a path with corners (scenario 'letters')")
        if needs == NEEDS_CORNERS and sc.trajectory.corners[0] >= duration:
            ck.fail(
                ("study", "metrics"),
                f"metric {name!r}: the flight ({duration:g} s) ends before the first corner "
                f"({sc.trajectory.corners[0]:g} s)",
            )
        if name == "post_transient_error" and duration <= sc.t_transient:
            ck.fail(
                ("study", "metrics"),
                f"metric {name!r} needs a flight longer than the start transient ({sc.t_transient:g} s)",
            )
    if len(set(metrics)) != len(metrics):
        ck.fail(("study", "metrics"), "lists a metric twice")

    study = Study(
        name=st.get("name", Path(source).stem),
        source=source,
        text=text,
        scenario=scenario_name,
        duration=duration,
        dt=dt,
        sampling=sampling,
        samples=samples,
        seed=int(seed),
        metrics=metrics,
        failure_error=failure_error,
        controllers=controllers,
        axes=axes,
        defaults=defaults,
        world=world,
        description=st.get("description", ""),
    )
    if study.n_flights > MAX_FLIGHTS:
        biggest = max(axes, key=lambda a: a.count).name if axes else "controller"
        what = ("study", "samples") if sampling != "grid" else ("vary", biggest)
        ck.fail(what, f"{study.n_flights:,} flights is more than the limit of {MAX_FLIGHTS:,}")
    return study


def _check_designs(ck: _Checker, controllers, axes, defaults) -> None:
    """Every controller must be designable at each end of every design quantity varied (the
    others at their defaults): a weight that leaves no stabilising design is the study file's
    error, reported at its line, not a failed flight."""
    from .flights import DESIGN, _controller

    varied = [a for a in axes if a.name in DESIGN]
    if not varied:
        return
    for axis in varied:
        for value in sorted(set(axis.extremes)):
            design = tuple(value if name == axis.name else defaults[name] for name in DESIGN)
            for c in controllers:
                try:
                    _controller(c, design)
                except ValueError as exc:
                    ck.fail(("vary", axis.name), f"{value:g}: the {c} design fails there: {exc}")


def _controllers(ck: _Checker, value) -> tuple:
    names = [value] if isinstance(value, str) else value
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        ck.fail(("vary", "controller"), f"must be a controller name or a list of them, got {value!r}")
    out = []
    for n in names:
        key = n.lower()
        if key not in controller_names():
            ck.fail(("vary", "controller"), f"unknown controller {n!r}; known: {', '.join(controller_names())}")
        if key in out:
            ck.fail(("vary", "controller"), f"lists {n!r} twice")
        out.append(key)
    return tuple(out)


def _axis(ck: _Checker, name: str, spec, sampling: str) -> Axis:
    path = ("vary", name)
    if name not in QUANTITIES:
        ck.unknown(path, ["controller", *QUANTITIES])
    q = QUANTITIES[name]

    def checked(p, v):
        v = ck.number(p, v)
        why = q.check(v)
        if why:
            ck.fail(p, f"{v:g}: {why} (allowed: {q.bounds_text()} {q.unit})".rstrip())
        return v

    if isinstance(spec, list):
        spec = {"values": spec}
        list_form = True
    else:
        list_form = False
    if not isinstance(spec, dict):
        return Axis(name, "fixed", (checked(path, spec),))
    for key in spec:
        if key not in RANGE_KEYS:
            ck.unknown((*path, str(key)), RANGE_KEYS)
    if "values" in spec:
        vp = path if list_form else (*path, "values")
        extra = [k for k in spec if k != "values"]
        if extra:
            ck.fail((*path, extra[0]), "values lists the values; it does not go with min, max or steps")
        vals = spec["values"]
        if not isinstance(vals, list) or not vals:
            ck.fail(vp, f"must be a non-empty list of numbers, got {vals!r}")
        return Axis(name, "values", tuple(checked(vp, v) for v in vals))
    for key in ("min", "max"):
        if key not in spec:
            ck.fail(path, f"a range needs min and max (or give values = [...]); {key} is missing")
    lo, hi = checked((*path, "min"), spec["min"]), checked((*path, "max"), spec["max"])
    if lo > hi:
        ck.fail((*path, "max"), f"max {hi:g} is below min {lo:g}")
    steps = spec.get("steps")
    if sampling == "grid":
        if steps is None and lo != hi:
            ck.fail(path, "grid sampling needs steps = N for a range (or give values = [...])")
        if steps is not None:
            steps = ck.number((*path, "steps"), steps, integer=True)
            if steps < 1 or (steps == 1 and lo != hi):
                ck.fail((*path, "steps"), f"{steps}: need at least 2 steps from {lo:g} to {hi:g}")
            if steps > MAX_FLIGHTS:
                ck.fail((*path, "steps"), f"{steps:,} is more than the limit of {MAX_FLIGHTS:,} flights")
    elif steps is not None:
        ck.fail((*path, "steps"), f"steps is for grid sampling; {sampling} sampling draws samples values")
    return Axis(name, "range", (lo, hi), steps)
