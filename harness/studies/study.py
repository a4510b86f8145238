"""Study files, run plans and run ids: parameter studies through FMI parameters.

A study file (TOML) names the cases, methods and vehicle presets, fixed
parameter values, a full-factorial grid and/or seeded Monte Carlo draws of
parameters of any of the FMUs, by their FMI names: controller names bare
(``Proposed_k1_u``, ``o``, ``X_max``), plant, trajectory and sensor names with a prefix
(``plant.d2``, ``trajectory.shape``, ``sensors.sigma_position``), as ``python -m harness
run --set`` takes them; a ``sensors.`` value puts ``NavigationSensors.fmu`` between plant
and controller. The plant's additive disturbance inputs ``plant.tau_du_ext`` ...
``plant.tau_dr_ext`` may be given too: the master never drives them, so the
value set at initialisation is a constant extra disturbance [N, N.m].

Example (``studies/case2_gain_map.toml``)::

    name = "case2_gain_map"
    cases = [2]
    methods = ["Proposed"]
    T = 150.0                       # s (default: the case's 150 s)
    h = 0.01                        # s

    [fixed]
    o = 1.0

    [grid]                          # full factorial: every combination
    Proposed_k1_u = [2.0, 5.0, 10.0, 20.0]
    o = [0.5, 1.0, 2.0]
    # "a+b" sets several parameters to the same value (one grid axis):
    # "Proposed_k2_u+Proposed_k2_q+Proposed_k2_r" = [1.0, 3.0]

    [monte_carlo]                   # seeded draws, the same for every case/method/grid point
    samples = 200
    seed = 1
    [monte_carlo.parameters]
    "plant.m1" = { relative = 0.2 }                     # uniform in nominal * (1 +- 0.2)
    "plant.d2" = { relative = 0.2, dist = "normal" }    # nominal * (1 + 0.2 N(0, 1))
    "plant.tau_du_ext" = { dist = "uniform", low = -5.0, high = 5.0 }
    "plant.W_GML" = { dist = "normal", mean = 36.26, std = 2.0 }
    "sensors.delay" = { dist = "choice", values = [0.0, 0.05, 0.1] }   # each 1/3
    # "a+b" draws one value for several parameters (absolute distributions only), e.g. a
    # delay the controller is told of: "sensors.delay+meas_delay" = { dist = "choice", ... }

``field = true`` (top level) starts ``[fixed]`` from the controller's field configuration
(:data:`auvctl.field.FIELD`, SPEC 6.4); ``[fixed]`` values override it.

The nominal value of a relative perturbation is the value the run would use
without it: the vehicle preset for ``m1..W_GML``, the case for the initial
state and selectors, otherwise the FMU's start value.

Every run has a deterministic id, the SHA-256 (first 16 hex digits) of its
canonical run specification (:func:`run_id`); the Parquet store is keyed by it.
"""
import hashlib
import itertools
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

from auvplant import interface as _plant_if

from ..cases import CASES, METHODS, PRESETS, SELECTORS, parameter_problem
from ..facts import FMU_NAMES, H
from ..cosim.master import RunSpec

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python < 3.11 only
    import tomli as tomllib

__all__ = ["StudyError", "Study", "Run", "load_study", "parse_study", "plan_runs", "run_id",
           "canonical_spec", "resolve_name", "FMU_FILES", "SELECTOR_NAMES"]

FMU_FILES = dict(FMU_NAMES)

#: Names of selector values (:data:`harness.cases.SELECTORS`, the FMUs' own tables; the FMUs
#: type selectors FMI Integer, so numbers work too).
SELECTOR_NAMES = {(fmu, name): names for fmu, table in SELECTORS.items()
                  for name, names in table.items()}

#: Plant inputs a study may hold constant (the additive disturbances ``tau_*_ext`` [N, N.m]).
PLANT_INPUTS = tuple(v.name for v in _plant_if.PLANT_INPUTS if v.name.endswith("_ext"))

TOP_KEYS = {"name", "description", "cases", "methods", "presets", "h", "T", "scheme", "field",
            "fixed", "grid", "monte_carlo", "metric"}
#: Store columns a study may plot (``metric = ...``; default rmse).
FIGURE_METRICS = ("rmse", "mae", "final_mae_20s", "max_error", "max_abs_X", "max_abs_M",
                  "max_abs_N", "tv_X", "tv_M", "tv_N")
MC_KEYS = {"samples", "seed", "parameters"}
DIST_KEYS = {"dist", "relative", "low", "high", "mean", "std", "nominal", "values"}


class StudyError(ValueError):
    """A bad study file; the message names the key and the value."""


@dataclass(frozen=True)
class Study:
    """A parsed study file (see the module docstring).

    Attributes
    ----------
    name : str
    cases, methods, presets : tuple
    h : float
        Communication step [s].
    T : float or None
        End time [s] (None: the case's).
    scheme : str
    fixed : dict
        ``{qualified name: value}`` set in every run.
    grid : dict
        ``{qualified name: list of values}`` (full factorial).
    samples, seed : int
        Monte Carlo draws and the seed of their generator.
    draws : dict
        ``{qualified name: distribution dict}``.
    """
    name: str
    cases: tuple = (1,)
    methods: tuple = ("Proposed",)
    presets: tuple = ("benchmark",)
    h: float = H
    T: float = None
    scheme: str = "gauss-seidel"
    fixed: dict = field(default_factory=dict)
    grid: dict = field(default_factory=dict)
    samples: int = 0
    seed: int = 0
    draws: dict = field(default_factory=dict)
    description: str = ""
    metric: str = "rmse"


@dataclass(frozen=True)
class Run:
    """One planned run: its id, spec, and the study coordinates it came from."""
    run_id: str
    spec: RunSpec
    point: dict          # grid values {qualified name: value}
    sample: int          # Monte Carlo sample index, -1 without Monte Carlo
    values: dict         # every varied value {qualified name: value} (grid + draws)


# -- names ---------------------------------------------------------------------------------
_MD_CACHE = {}


def _model_variables(fmu_dir, which):
    from fmpy import read_model_description
    path = Path(fmu_dir) / f"{FMU_FILES[which]}.fmu"
    key = str(path.resolve())
    if key not in _MD_CACHE:
        if not path.exists():
            raise StudyError(f"{path} not found; build the FMUs with 'make fmus'")
        md = read_model_description(str(path))
        _MD_CACHE[key] = {v.name: v for v in md.modelVariables}
    return _MD_CACHE[key]


def resolve_name(name, fmu_dir, key="parameter"):
    """``"plant.d2"`` -> ``("plant", "d2", variable)``; bare names are the controller's.

    Raises
    ------
    StudyError
        Unknown prefix, unknown variable, or a variable that is not a parameter
        (the plant's ``tau_*_ext`` inputs are accepted).
    """
    if not isinstance(name, str) or not name:
        raise StudyError(f"{key}: parameter name must be a non-empty string, got {name!r}")
    which, _, short = name.rpartition(".")
    which = which or "controller"
    if which not in FMU_FILES:
        raise StudyError(f"{key}: unknown prefix {which!r} in {name!r}; use plant., trajectory. "
                         f"or sensors. (controller names go bare)")
    var = _model_variables(fmu_dir, which).get(short)
    ok = var is not None and (var.causality == "parameter"
                              or (which == "plant" and short in PLANT_INPUTS))
    if not ok:
        kind = "no variable" if var is None else f"a {var.causality}, not a parameter,"
        hint = " (plant and trajectory names take the prefix plant. or trajectory.)" \
            if which == "controller" else ""
        raise StudyError(f"{key}: {FMU_FILES[which]} has {kind} named {short!r}{hint}")
    if which == "controller" and short == "method":
        raise StudyError(f"{key}: choose methods with the top-level key 'methods', not a parameter")
    return which, short, var


def _value(which, short, var, value, key):
    """Check and convert one value for ``var`` (numbers; selector names; strings)."""
    if var.type == "String":
        if not isinstance(value, str):
            raise StudyError(f"{key}: bad value {value!r} for {short}; a string expected")
        return value
    if var.type == "Integer":
        names = SELECTOR_NAMES.get((which, short), {})
        if isinstance(value, str):
            if value not in names:
                raise StudyError(f"{key}: bad value {value!r} for {short}; choose one of "
                                 + ", ".join(f"{n} ({v})" for n, v in names.items()))
            return names[value]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
            raise StudyError(f"{key}: bad value {value!r} for {short}; an integer expected")
        value = int(value)
        if names and value not in names.values():
            raise StudyError(f"{key}: bad value {value!r} for {short}; choose one of "
                             + ", ".join(f"{n} ({v})" for n, v in names.items()))
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise StudyError(f"{key}: bad value {value!r} for {short}; a finite number expected")
    value = float(value)
    problem = parameter_problem(which, short, value)        # the FMU's own words first
    if problem:
        raise StudyError(f"{key}: {problem}")
    for bound, test in (("min", lambda b: value < b), ("max", lambda b: value > b)):
        b = getattr(var, bound, None)
        if b not in (None, "") and test(float(b)):
            raise StudyError(f"{key}: value {value!r} for {short} outside its {bound} {b}")
    return value


def _check_physical(which, short, value, where):
    """Reject values an FMU would refuse at initialisation, before any run starts (a
    failed initialisation costs a run and, with some hosts, the FMU instance): the
    FMU's own rule and message (:func:`harness.cases.parameter_problem`)."""
    problem = parameter_problem(which, short, value)
    if problem:
        raise StudyError(f"{where}: {problem}")


def qualified(which, short):
    """The study-file spelling of a name: bare for the controller, prefixed otherwise."""
    return short if which == "controller" else f"{which}.{short}"


# -- parsing -------------------------------------------------------------------------------
def _type(key, value, types, what):
    if isinstance(value, bool) or not isinstance(value, types):
        raise StudyError(f"{key}: {what} expected, got {value!r}")
    return value


def _list(doc, key, default, check):
    if key not in doc:
        return default
    v = doc[key]
    if not isinstance(v, list):
        v = [v]
    if not v:
        raise StudyError(f"{key}: at least one value expected")
    return tuple(check(f"{key}[{i}]", x) for i, x in enumerate(v))


def parse_study(doc, fmu_dir="build", name=None):
    """Check a study document (the dict of a TOML file) and return a :class:`Study`.

    Raises
    ------
    StudyError
        With one line naming the key at fault.
    """
    if not isinstance(doc, dict):
        raise StudyError("study file: a table expected")
    for k in doc:
        if k not in TOP_KEYS:
            raise StudyError(f"{k}: unknown key; expected one of {', '.join(sorted(TOP_KEYS))}")

    def case(key, v):
        if v not in CASES or isinstance(v, bool):
            raise StudyError(f"{key}: unknown case {v!r}; choose 1 or 2")
        return int(v)

    def method(key, v):
        if v not in METHODS:
            raise StudyError(f"{key}: unknown method {v!r}; choose one of {', '.join(METHODS)}")
        return v

    def preset(key, v):
        if v not in PRESETS:
            raise StudyError(f"{key}: unknown preset {v!r}; choose one of {', '.join(PRESETS)}")
        return v

    study_name = doc.get("name", name or "study")
    _type("name", study_name, str, "a string")
    if not study_name or any(c in study_name for c in "/\\"):
        raise StudyError(f"name: {study_name!r} must be a non-empty name without slashes")
    h = float(_type("h", doc.get("h", 0.01), (int, float), "a number [s]"))
    if not (h > 0 and math.isfinite(h)):
        raise StudyError(f"h: communication step {h!r} must be finite and > 0")
    T = doc.get("T")
    if T is not None:
        T = float(_type("T", T, (int, float), "a number [s]"))
        if not (T > 0 and math.isfinite(T)):
            raise StudyError(f"T: end time {T!r} must be finite and > 0")
        if T < h:
            raise StudyError(f"T: end time {T!r} shorter than one step h = {h!r}")
    scheme = doc.get("scheme", "gauss-seidel")
    if scheme not in ("gauss-seidel", "jacobi"):
        raise StudyError(f"scheme: unknown scheme {scheme!r}; choose gauss-seidel or jacobi")

    fixed = {}
    use_field = doc.get("field", False)
    if not isinstance(use_field, bool):
        raise StudyError(f"field: true or false expected, got {use_field!r}")
    if use_field:
        from auvctl.field import FIELD      # the controller's field configuration (SPEC 6.4)
        fixed.update(FIELD)
    fixed_doc = _type("fixed", doc.get("fixed", {}), dict, "a table")
    for n, v in fixed_doc.items():
        which, short, var = resolve_name(n, fmu_dir, f"fixed.{n}")
        val = _value(which, short, var, v, f"fixed.{n}")
        _check_physical(which, short, val, f"fixed.{n}")
        fixed[qualified(which, short)] = val

    grid = {}
    grid_doc = _type("grid", doc.get("grid", {}), dict, "a table")
    for n, vs in grid_doc.items():
        parts = [resolve_name(part.strip(), fmu_dir, f"grid.{n}") for part in n.split("+")]
        if not isinstance(vs, list) or not vs:
            raise StudyError(f"grid.{n}: a non-empty list of values expected, got {vs!r}")
        vals = []
        for i, v in enumerate(vs):
            for which, short, var in parts:
                val = _value(which, short, var, v, f"grid.{n}[{i}]")
                _check_physical(which, short, val, f"grid.{n}[{i}]")
            vals.append(val)
        if len(set(vals)) != len(vals):
            raise StudyError(f"grid.{n}: repeated values in {vs!r}")
        q = "+".join(qualified(which, short) for which, short, _ in parts)
        for part in q.split("+"):
            if part in fixed or any(part in k.split("+") for k in grid):
                raise StudyError(f"grid.{n}: {part} is set twice (in [fixed] or another grid key)")
        grid[q] = vals

    samples, seed, draws = 0, 0, {}
    if "monte_carlo" in doc:
        mc = _type("monte_carlo", doc["monte_carlo"], dict, "a table")
        for k in mc:
            if k not in MC_KEYS:
                raise StudyError(f"monte_carlo.{k}: unknown key; expected samples, seed, parameters")
        samples = _type("monte_carlo.samples", mc.get("samples"), int, "an integer number of draws")
        if samples < 1:
            raise StudyError(f"monte_carlo.samples: {samples!r} must be >= 1")
        seed = _type("monte_carlo.seed", mc.get("seed", 0), int, "an integer seed")
        params = _type("monte_carlo.parameters", mc.get("parameters"), dict, "a table of distributions")
        if not params:
            raise StudyError("monte_carlo.parameters: at least one parameter expected")
        for n, d in params.items():
            key = f"monte_carlo.parameters.{n}"
            parts = [resolve_name(part.strip(), fmu_dir, key) for part in n.split("+")]
            for which, short, var in parts:
                if var.type not in ("Real",) and short not in PLANT_INPUTS:
                    raise StudyError(f"{key}: only Real parameters can be drawn ({short} is {var.type})")
            q = "+".join(qualified(which, short) for which, short, _ in parts)
            for part in q.split("+"):
                if part in fixed or any(part in k.split("+") for k in grid) or any(
                        part in k.split("+") for k in draws):
                    raise StudyError(f"{key}: {part} is also set in [grid], [fixed] or another draw")
            draws[q] = _distribution(d, key)
            if len(parts) > 1 and draws[q]["kind"] == "relative":
                raise StudyError(f"{key}: parameters drawn together (a+b) take an absolute "
                                 f"distribution (uniform, normal or choice), not relative")
    metric = doc.get("metric", "rmse")
    if metric not in FIGURE_METRICS:
        raise StudyError(f"metric: unknown metric {metric!r}; choose one of {', '.join(FIGURE_METRICS)}")
    return Study(name=study_name, cases=_list(doc, "cases", (1,), case),
                 methods=_list(doc, "methods", ("Proposed",), method),
                 presets=_list(doc, "presets", ("benchmark",), preset), h=h, T=T, scheme=scheme,
                 fixed=fixed, grid=grid, samples=samples, seed=seed, draws=draws,
                 description=str(doc.get("description", "")), metric=metric)


def _distribution(d, key):
    if not isinstance(d, dict):
        raise StudyError(f"{key}: a distribution table expected, e.g. {{ relative = 0.2 }}, got {d!r}")
    for k in d:
        if k not in DIST_KEYS:
            raise StudyError(f"{key}.{k}: unknown key; expected one of {', '.join(sorted(DIST_KEYS))}")

    def num(k, positive=False):
        if k not in d:
            raise StudyError(f"{key}: missing '{k}'")
        v = _type(f"{key}.{k}", d[k], (int, float), "a number")
        if not math.isfinite(v) or (positive and not v > 0):
            raise StudyError(f"{key}.{k}: {v!r} must be finite" + (" and > 0" if positive else ""))
        return float(v)

    if "relative" in d:
        dist = d.get("dist", "uniform")
        if dist not in ("uniform", "normal"):
            raise StudyError(f"{key}.dist: unknown distribution {dist!r}; choose uniform or normal")
        out = {"kind": "relative", "dist": dist, "relative": num("relative", True)}
        if "nominal" in d:
            out["nominal"] = num("nominal")
        return out
    dist = d.get("dist")
    if dist == "uniform":
        low, high = num("low"), num("high")
        if not low < high:
            raise StudyError(f"{key}: low = {low!r} must be < high = {high!r}")
        return {"kind": "uniform", "low": low, "high": high}
    if dist == "normal":
        return {"kind": "normal", "mean": num("mean"), "std": num("std", True)}
    if dist == "choice":
        values = _type(f"{key}.values", d.get("values"), list, "a list of numbers")
        if not values or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                 and math.isfinite(v) for v in values):
            raise StudyError(f"{key}.values: {values!r} must be a non-empty list of finite numbers")
        return {"kind": "choice", "values": [float(v) for v in values]}
    raise StudyError(f"{key}.dist: unknown or missing distribution {dist!r}; choose uniform, "
                     f"normal or choice, or give relative = FRACTION")


def load_study(path, fmu_dir="build"):
    """Read and check a TOML study file; returns a :class:`Study`."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except FileNotFoundError:
        raise StudyError(f"study file {path} not found") from None
    except tomllib.TOMLDecodeError as e:
        raise StudyError(f"{path}: not valid TOML ({e})") from None
    return parse_study(doc, fmu_dir, name=path.stem)


# -- run plan ------------------------------------------------------------------------------
def canonical_spec(spec):
    """The run specification as a canonical JSON string (sorted keys, end time resolved)."""
    doc = {"case": spec.case, "method": spec.method, "preset": spec.preset, "h": float(spec.h),
           "T": float(spec.end_time), "scheme": spec.scheme,
           "controller": {k: spec.controller[k] for k in sorted(spec.controller)},
           "plant": {k: spec.plant[k] for k in sorted(spec.plant)},
           "trajectory": {k: spec.trajectory[k] for k in sorted(spec.trajectory)}}
    if spec.sensors is not None:      # only then: the ids of runs without sensors stay as they were
        doc["sensors"] = {k: spec.sensors[k] for k in sorted(spec.sensors)}
    return json.dumps(doc, sort_keys=True, separators=(",", ":"))


def run_id(spec):
    """Deterministic id of a run: the first 16 hex digits of SHA-256 of :func:`canonical_spec`.

    Two specs that set the same values (in any order, T given or left to the
    case default) have the same id.
    """
    return hashlib.sha256(canonical_spec(spec).encode()).hexdigest()[:16]


def nominal_value(name, case, preset, fmu_dir="build"):
    """The value a run of ``case``/``preset`` uses for ``name`` when nothing overrides it."""
    which, short, var = resolve_name(name, fmu_dir)
    if short in PRESETS[preset] and which in ("controller", "plant"):
        return float(PRESETS[preset][short])
    if which == "plant":
        pp = CASES[case].plant_params()
        if short in pp:
            return float(pp[short])
    if which == "trajectory" and short == "shape":
        return CASES[case].shape
    return var.start if var.type == "String" else float(var.start)


def _draw_table(study):
    """Standardised draws ``{name: array (samples,)}``: uniform on [-1, 1] or N(0, 1) for
    relative and normal kinds, uniform on [0, 1] for uniform. Sample ``i`` comes from its
    own generator ``numpy.random.default_rng([seed, i])``, parameters in sorted order, so a
    draw depends neither on the number of samples (a smaller study is a prefix of a bigger
    one) nor on the order of the parameters in the file."""
    import numpy as np
    names = sorted(study.draws)
    out = {n: np.empty(study.samples) for n in names}
    for i in range(study.samples):
        rng = np.random.default_rng([study.seed, i])
        for name in names:
            d = study.draws[name]
            if d["kind"] in ("uniform", "choice"):
                out[name][i] = rng.uniform(0.0, 1.0)
            elif d["kind"] == "normal" or d.get("dist") == "normal":
                out[name][i] = rng.standard_normal()
            else:
                out[name][i] = rng.uniform(-1.0, 1.0)
    return out


def _apply_draw(d, z, nominal):
    if d["kind"] == "choice":          # each value with probability 1/n
        return d["values"][min(int(z * len(d["values"])), len(d["values"]) - 1)]
    if d["kind"] == "uniform":
        return d["low"] + (d["high"] - d["low"]) * z
    if d["kind"] == "normal":
        return d["mean"] + d["std"] * z
    return d.get("nominal", nominal) * (1.0 + d["relative"] * z)


def _spec_with(base, values):
    """``base`` with ``values``; gains of the other methods (``<method>_...``) are left out,
    as they do not act in this run, so a run's id does not depend on them."""
    others = tuple(f"{m}_" for m in METHODS if m != base.method)
    ctl, plant, traj, sens = {}, {}, {}, {}
    for key, v in values.items():
        for n in key.split("+"):          # a grid key "a+b+c" sets a, b and c alike
            which, _, short = n.rpartition(".")
            if not which and short.startswith(others):
                continue
            {"": ctl, "plant": plant, "trajectory": traj, "sensors": sens}[which][short] = v
    # a sensors. value puts NavigationSensors.fmu between plant and controller
    return base.with_(controller=ctl, plant=plant, trajectory=traj,
                      sensors=sens if sens else base.sensors)


def plan_runs(study, fmu_dir="build"):
    """All runs of ``study``: cases x methods x presets x grid points x samples.

    Monte Carlo draws are common to every case, method, preset and grid point
    (common random numbers), so comparisons between them see the same vehicles.

    Returns
    -------
    list of Run
    """
    names = list(study.grid)
    points = [dict(zip(names, combo)) for combo in itertools.product(*study.grid.values())] or [{}]
    z = _draw_table(study) if study.samples else {}
    samples = range(study.samples) if study.samples else [-1]
    runs, seen = [], set()
    for preset in study.presets:
        for case in study.cases:
            nominals = {n: nominal_value(n, case, preset, fmu_dir) for n in study.draws
                        if "+" not in n}
            for method in study.methods:
                base = RunSpec(case=case, method=method, preset=preset, h=study.h, T=study.T,
                               scheme=study.scheme)
                for point in points:
                    for i in samples:
                        drawn = {}
                        for n, d in study.draws.items():
                            v = float(_apply_draw(d, z[n][i], nominals.get(n)))
                            for part in n.split("+"):
                                which, short, _ = resolve_name(part, fmu_dir)
                                try:
                                    _check_physical(which, short, v, f"monte_carlo.parameters.{n}")
                                except StudyError as e:
                                    raise StudyError(f"{e} in sample {i}; narrow the distribution") from None
                            drawn[n] = v
                        values = {**study.fixed, **point, **drawn}
                        spec = _spec_with(base, values)
                        rid = run_id(spec)
                        if rid in seen:
                            continue
                        seen.add(rid)
                        runs.append(Run(rid, spec, dict(point), i, {**point, **drawn}))
    return runs
