"""NavigationSensors: the sensor model (``auvsensors``) and its FMU (FMI 2.0 and 3.0).

* zero settings are an exact pass-through, bit for bit (-0.0, subnormals, huge values);
* the noise: mean, variance, normality (scipy's Kolmogorov-Smirnov test, an independent
  source), no correlation between channels or steps, over 10^5 samples per channel
  group from the model, and over a short FMU run;
* the delay is exact in steps, and a delay not a multiple of h is refused at the first
  doStep with a message naming delay and h;
* the same seed gives the same outputs after an FMU-state restore (get/set and
  serialise/deserialise into another instance); different seeds differ.

The closed-loop tests (harness schemes, libcosim, SSP, C host) are further down.
"""
import math
import random
import struct
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from auvmodel.vehicle import STATE_NAMES, STATE_UNITS
from auvsensors.interface import (CHANNELS, CHANNEL_UNITS, GROUPS, MEASURED_NAMES, SensorParams,
                                  validate_sensor_params)
from auvsensors.sensors import Sensor, delay_steps, normals, step_index

BUILD_DIR = Path(__file__).resolve().parents[1] / "build"
SIGMAS = {"sigma_position": 0.3, "sigma_attitude": 0.02, "sigma_velocity": 0.05,
          "sigma_rate": 0.004}


def bits(xs):
    return struct.pack(f"<{len(xs)}d", *xs)


def test_channels_are_the_plant_state():
    assert CHANNELS == STATE_NAMES
    assert CHANNEL_UNITS == STATE_UNITS
    assert MEASURED_NAMES == tuple(n + "_m" for n in STATE_NAMES)
    assert sorted(c for _, chans, _ in GROUPS for c in chans) == sorted(CHANNELS)


# ---------------------------------------------------------------------------
# the model
# ---------------------------------------------------------------------------
SPECIAL = [-0.0, 0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1e308, -1e308, 0.1, -3.5, 1 / 3]


def _inputs(k, rng):
    return [rng.choice(SPECIAL) if rng.random() < 0.3 else rng.uniform(-100, 100)
            for _ in CHANNELS]


def test_zero_settings_are_an_exact_pass_through_of_the_model():
    rng = random.Random(4)
    s = Sensor(SensorParams(seed=123))      # seed alone changes nothing
    for k in range(2000):
        x = _inputs(k, rng)
        assert bits(s.step(x, k * 0.01, 0.01)) == bits(x)
    x = [-0.0] * 10
    assert bits(Sensor(SensorParams()).measure(x, 0)) == bits(x)


def test_a_zero_sigma_channel_group_is_copied_while_others_are_noisy():
    s = Sensor(SensorParams(sigma_rate=0.1, seed=2))
    x = [-0.0] * 10
    y = s.measure(x, 5)
    assert bits(y[:8]) == bits(x[:8])
    assert y[8] != 0.0 and y[9] != 0.0


def _model_samples(params, n):
    """``n`` steps of the noise alone: the model fed the zero state."""
    s = Sensor(params)
    zero = [0.0] * 10
    return np.array([s.step(zero, k * 0.01, 0.01) for k in range(n)])


def test_noise_statistics_over_1e5_samples_per_group():
    from scipy import stats
    n = 100_000
    y = _model_samples(SensorParams(**SIGMAS, seed=20), n)
    for name, chans, _ in GROUPS:
        sigma = SIGMAS[name]
        cols = [CHANNELS.index(c) for c in chans]
        for i in cols:
            z = y[:, i] / sigma
            # mean and variance of n standard normals: sd 1/sqrt(n) and sqrt(2/n); 5 sd bounds
            assert abs(z.mean()) < 5 / math.sqrt(n), (CHANNELS[i], z.mean())
            assert abs(z.var() - 1.0) < 5 * math.sqrt(2 / n), (CHANNELS[i], z.var())
            # normality against scipy's normal distribution (independent code)
            assert stats.kstest(z, "norm").pvalue > 1e-3, CHANNELS[i]
            # white: no correlation between successive steps
            r1 = np.corrcoef(z[:-1], z[1:])[0, 1]
            assert abs(r1) < 5 / math.sqrt(n), (CHANNELS[i], r1)
    # independent channels: every pair of channels uncorrelated
    c = np.corrcoef(y.T)
    off = c[~np.eye(10, dtype=bool)]
    assert np.max(np.abs(off)) < 5 / math.sqrt(n)


def test_noise_is_a_function_of_seed_step_and_channel():
    a, b = normals(1, 10), normals(1, 10)
    assert a == b and len(a) == 10
    assert normals(1, 10, 3) == a[:3]           # channel i does not depend on n
    assert normals(2, 10) != a and normals(1, 11) != a
    assert step_index(0.30000000000000004, 0.0, 0.1) == 3
    assert step_index(1000.0 - 1e-9, 0.0, 0.01) == 100000


def test_delay_steps():
    assert delay_steps(0.0, 0.01) == 0
    assert delay_steps(0.05, 0.01) == 5
    assert delay_steps(0.3, 0.1) == 3            # 2.9999999999999996
    with pytest.raises(ValueError, match=r"delay = 0\.025 s is not a multiple of the "
                                         r"communication step h = 0\.01 s"):
        delay_steps(0.025, 0.01)
    with pytest.raises(ValueError, match="more than 100000"):
        delay_steps(2000.0, 0.01)


def test_the_model_delay_is_exact_in_steps():
    D = 4
    s = Sensor(SensorParams(delay=D * 0.02), h=None)
    xs = [[float(k * 10 + i) for i in range(10)] for k in range(30)]
    for k, x in enumerate(xs):
        assert list(s.step(x, k * 0.02, 0.02)) == xs[max(0, k - D)]


def test_parameter_checks_name_the_parameter_and_value():
    problems = validate_sensor_params(SensorParams(sigma_rate=-1.0, delay=math.inf))
    assert problems == ["sigma_rate = -1.0 must be >= 0 (0 = no noise)",
                        "delay = inf is not a finite number"]
    assert validate_sensor_params(SensorParams(**SIGMAS, delay=0.5, seed=-2 ** 31)) == []


def test_the_model_refuses_nonfinite_inputs_and_a_changed_step():
    s = Sensor(SensorParams(delay=0.02))
    with pytest.raises(ValueError, match=r"input\(s\) not finite: q = nan"):
        s.step([0.0] * 8 + [math.nan, 0.0], 0.0, 0.01)
    assert s.h is None                               # left as it was
    s.step([0.0] * 10, 0.0, 0.01)
    with pytest.raises(ValueError, match=r"communication step h = 0\.02 s differs"):
        s.step([0.0] * 10, 0.01, 0.02)


# ---------------------------------------------------------------------------
# the FMU (fmpy's FMU2Slave / FMU3Slave through harness.cosim.fmu.Slave)
# ---------------------------------------------------------------------------
@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def sensor_fmu(request, fmus):
    from conftest import BUILD
    return BUILD / ("" if request.param == 2 else "fmi3") / "NavigationSensors.fmu"


def _open(path, params=None, x0=None):
    from harness.cosim.fmu import Slave
    s = Slave(path, "sensors")
    s.setup(0.0, params or {})
    s.set_real(s.refs(CHANNELS), list(x0 if x0 is not None else [0.0] * 10))
    s.initialize()
    return s


def _run(s, xs, h, k0=0):
    """Set ``xs[k]``, doStep(t_k), read the outputs; returns the outputs per step."""
    vin, vout = s.refs(CHANNELS), s.refs(MEASURED_NAMES)
    out = []
    for k, x in enumerate(xs, start=k0):
        s.set_real(vin, list(x))
        s.do_step(k * h, h)
        out.append(s.get_real(vout))
    return out


def test_fmu_zero_settings_are_an_exact_pass_through(sensor_fmu):
    rng = random.Random(8)
    xs = [_inputs(k, rng) for k in range(300)]
    s = _open(sensor_fmu, x0=xs[0])
    try:
        assert bits(s.get_real(s.refs(MEASURED_NAMES))) == bits(xs[0])   # initialization mode
        for x, y in zip(xs, _run(s, xs, 0.01)):
            assert bits(y) == bits(x)
    finally:
        s.free()


def test_fmu_noise_statistics_over_a_short_run(sensor_fmu):
    n = 3000
    s = _open(sensor_fmu, {**SIGMAS, "seed": 5})
    try:
        y = np.array(_run(s, [[0.0] * 10] * n, 0.01))
    finally:
        s.free()
    for name, chans, _ in GROUPS:
        z = y[:, [CHANNELS.index(c) for c in chans]].ravel() / SIGMAS[name]
        m = len(z)
        assert abs(z.mean()) < 5 / math.sqrt(m) and abs(z.var() - 1) < 5 * math.sqrt(2 / m), name
    # the FMU runs the model: the same samples, bit for bit
    assert bits(y.ravel()) == bits(_model_samples(SensorParams(**SIGMAS, seed=5), n).ravel())


def test_fmu_delay_is_exact_in_steps(sensor_fmu):
    h, D = 0.05, 3
    xs = [[float(100 * k + i) for i in range(10)] for k in range(40)]
    s = _open(sensor_fmu, {"delay": D * h}, x0=xs[0])
    try:
        assert s.get_real(s.refs(MEASURED_NAMES)) == xs[0]
        for k, y in enumerate(_run(s, xs, h)):
            assert y == xs[max(0, k - D)], k
    finally:
        s.free()


def test_fmu_refuses_a_delay_not_a_multiple_of_h(sensor_fmu):
    from harness.cosim.fmu import FMUError
    s = _open(sensor_fmu, {"delay": 0.025})
    try:
        with pytest.raises(FMUError) as e:
            s.do_step(0.0, 0.01)
        log = " | ".join(m for _, _, m in s.messages)
        assert "discard" in str(e.value)
        assert "delay = 0.025 s is not a multiple of the communication step h = 0.01 s" in log
    finally:
        s.free()


def test_fmu_refuses_invalid_parameters_by_name(sensor_fmu):
    from harness.cosim.fmu import FMUError, Slave
    s = Slave(sensor_fmu, "sensors")
    try:
        s.setup(0.0, {"sigma_position": -0.1})
        with pytest.raises(FMUError, match=r"sigma_position = -0\.1 must be >= 0"):
            s.initialize()
    finally:
        s.free()


def _state_calls(s):
    f = s.fmu
    if s.fmi == 2:
        return f.getFMUstate, f.setFMUstate, f.serializeFMUstate, f.deSerializeFMUstate
    return f.getFMUState, f.setFMUState, f.serializeFMUState, f.deserializeFMUState


def test_fmu_same_seed_same_noise_after_state_restore(sensor_fmu):
    h = 0.01
    params = {**SIGMAS, "delay": 0.03, "seed": 77}
    rng = random.Random(3)
    xs = [[rng.uniform(-5, 5) for _ in range(10)] for _ in range(120)]
    s = _open(sensor_fmu, params, x0=xs[0])
    other = _open(sensor_fmu, params, x0=xs[0])
    try:
        get, set_, ser, deser = _state_calls(s)
        first = _run(s, xs[:60], h)
        saved = get()
        blob = ser(saved)
        tail = _run(s, xs[60:], h, 60)
        set_(saved)                                     # get/set restore
        assert _run(s, xs[60:], h, 60) == tail
        oget, oset, _, odeser = _state_calls(other)
        oset(odeser(blob))                              # serialised into another instance
        assert _run(other, xs[60:], h, 60) == tail
        # a fresh instance with the same seed: the same run
        fresh = _open(sensor_fmu, params, x0=xs[0])
        try:
            assert _run(fresh, xs, h) == first + tail
        finally:
            fresh.free()
        # another seed: other noise on every step
        diff = _open(sensor_fmu, {**params, "seed": 78}, x0=xs[0])
        try:
            ys = _run(diff, xs, h)
            assert all(a != b for a, b in zip(ys, first + tail))
        finally:
            diff.free()
    finally:
        s.free()
        other.free()


# ---------------------------------------------------------------------------
# the harness's master (harness.cosim.master): plant -> sensors -> controller
# ---------------------------------------------------------------------------
NOISY = {**SIGMAS, "seed": 11}


@pytest.fixture(scope="module")
def sim(fmus):
    from harness.cosim.master import CoSimulation
    with CoSimulation(fmus["AUVController"].parent) as s:
        yield s


def _noise(res, D=0):
    """The measurement minus the (delayed) true state, per step."""
    x = res.columns(list(STATE_NAMES))
    xd = np.vstack([np.repeat(x[:1], D, axis=0), x[:len(x) - D]]) if D else x
    return res.columns(list(MEASURED_NAMES)) - xd, xd


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi", "jacobi-zero-start"])
def test_zero_setting_sensors_leave_the_closed_loop_bit_for_bit(sim, scheme):
    from harness.cosim.master import COLUMNS, RunSpec
    spec = RunSpec(case=2, method="NTSMC", T=3, scheme=scheme)
    bare, sensed = sim.run(spec), sim.run(spec.with_(sensors={}))
    assert bare.status == sensed.status and len(bare.data) == len(sensed.data) > 100
    assert bits(bare.data.ravel()) == bits(sensed.data[:, :len(COLUMNS)].ravel())
    first = 1 if scheme == "jacobi-zero-start" else 0    # there the sensors start from 0 too
    assert bits(sensed.columns(list(MEASURED_NAMES))[first:].ravel()) == \
        bits(sensed.columns(list(STATE_NAMES))[first:].ravel())


def test_closed_loop_delay_is_exact_in_steps(sim):
    from harness.cosim.master import RunSpec
    D, h = 7, 0.01
    res = sim.run(RunSpec(case=1, T=2, h=h, sensors={"delay": D * h}))
    assert res.status == "ok"
    noise, _ = _noise(res, D)
    assert np.all(noise == 0.0)          # x_m(t_k) = x(t_{k-D}) exactly, x(t_0) for k < D
    bare = sim.run(RunSpec(case=1, T=2, h=h))
    assert not np.array_equal(bare.column("X"), res.column("X"))   # the controller saw it


def test_same_seed_same_noise_under_gauss_seidel_and_jacobi(sim):
    from harness.cosim.master import RunSpec
    spec = RunSpec(case=1, T=3, sensors={**NOISY, "delay": 0.03})
    gs, ja = sim.run(spec), sim.run(spec.with_(scheme="jacobi"))
    assert gs.status == ja.status == "ok"
    assert not np.array_equal(gs.column("x"), ja.column("x"))     # different loops ...
    n_gs, _ = _noise(gs, 3)
    n_ja, _ = _noise(ja, 3)
    assert np.allclose(n_gs, n_ja, rtol=0, atol=1e-12)            # ... the same noise
    # the noise is the model's, sample by sample
    sig = np.array([SIGMAS[s] for s in
                    ("sigma_position",) * 3 + ("sigma_attitude",) * 2 + ("sigma_velocity",) * 3
                    + ("sigma_rate",) * 2])
    expect = np.array([normals(NOISY["seed"], k) for k in range(len(gs.data))]) * sig
    assert np.allclose(n_gs, expect, rtol=0, atol=1e-12)
    again = sim.run(spec)
    assert bits(again.data.ravel()) == bits(gs.data.ravel())
    other = sim.run(spec.with_(sensors={**NOISY, "delay": 0.03, "seed": 12}))
    n_other, _ = _noise(other, 3)
    assert np.all(np.abs(n_other - n_gs).sum(axis=1) > 0)


def test_runspec_refuses_bad_sensor_settings():
    from harness.cosim.master import RunSpec
    with pytest.raises(ValueError, match=r"delay = 0\.015 s is not a multiple of the "
                                         r"communication step h = 0\.01 s"):
        RunSpec(sensors={"delay": 0.015})
    with pytest.raises(ValueError, match=r"sigma_rate = -1\.0 must be >= 0"):
        RunSpec(sensors={"sigma_rate": -1.0})
    with pytest.raises(ValueError, match=r"unknown sensor parameter 'sigma_x'"):
        RunSpec(sensors={"sigma_x": 1.0})


def test_cli_sets_sensor_parameters(fmus, tmp_path, capsys):
    import json
    from harness.cli import main
    folder = str(fmus["AUVController"].parent)
    out = tmp_path / "runs"
    assert main(["--fmus", folder, "run", "--case", "1", "--T", "1", "--out", str(out),
                 "--set", "sensors.sigma_position=0.2", "--set", "sensors.delay=0.02",
                 "--set", "sensors.seed=4"]) == 0
    csv = next(out.glob("*.csv"))
    assert "sensors.sigma_position=0.2" in csv.name and "sensors.delay=0.02" in csv.name
    from harness.cosim.master import read_csv
    header = csv.read_text().splitlines()[0]
    assert '"x_m"' in header and '"r_m"' in header
    assert json.loads(csv.with_suffix(".json").read_text())["csv"] == str(csv)
    capsys.readouterr()
    assert main(["--fmus", folder, "run", "--T", "1", "--out", str(out),
                 "--set", "sensors.delay=0.015"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "delay = 0.015 s is not a multiple" in err
    assert main(["--fmus", folder, "run", "--T", "1", "--out", str(out),
                 "--set", "sensors.sigma_position=-1"]) == 2
    assert "sigma_position" in capsys.readouterr().err
    back = read_csv(csv)
    assert back.data.shape == (100, 58) and back.spec.sensors == {
        "sigma_position": 0.2, "delay": 0.02, "seed": 4}
    assert np.any(back.column("x_m") != back.column("x"))


# ---------------------------------------------------------------------------
# libcosim (OSP) and the SSP package: Jacobi importers, one step of delay more
# ---------------------------------------------------------------------------
H = 2.0 ** -7          # exact binary communication points (as tests/test_osp_ssp.py)


@pytest.mark.parametrize("D", [0, 2])
def test_libcosim_with_sensors_is_harness_jacobi_with_one_step_more_delay(sim, D):
    """libcosim cannot give the controller the sensors' output of t_k within the step:
    it reads the previous doStep's, so sensors with ``delay = D h`` in libcosim are the
    harness's ``jacobi`` with ``delay = (D + 1) h`` (zero noise), bit for bit."""
    pytest.importorskip("libcosimpy")
    from harness.cosim.master import RunSpec
    from harness.cosim.osp import run_libcosim
    spec = RunSpec(case=1, T=2, h=H, scheme="jacobi", sensors={"delay": D * H})
    lc = run_libcosim(spec, BUILD_DIR)
    assert lc.status == "ok" and lc.names[-10:] == tuple(MEASURED_NAMES)
    assert bits(lc.data.ravel()) == bits(sim.run(spec.with_(sensors={"delay": (D + 1) * H}))
                                         .data.ravel())
    assert not np.array_equal(lc.data, sim.run(spec).data)    # not the harness's own delay


def test_libcosim_noise_is_the_seed_s_one_step_late(sim):
    """With noise, libcosim's controller reads at t_k the measurement of step k - 1:
    the sensors' noise sample k - 1 (same seed, same samples as every master)."""
    pytest.importorskip("libcosimpy")
    from harness.cosim.master import RunSpec
    from harness.cosim.osp import run_libcosim
    lc = run_libcosim(RunSpec(case=1, T=1, h=H, scheme="jacobi", sensors=NOISY), BUILD_DIR)
    assert lc.status == "ok"
    x, y = lc.columns(list(STATE_NAMES)), lc.columns(list(MEASURED_NAMES))
    sig = np.array([SIGMAS[n] for n in ("sigma_position",) * 3 + ("sigma_attitude",) * 2
                    + ("sigma_velocity",) * 3 + ("sigma_rate",) * 2])
    expect = np.array([normals(NOISY["seed"], k) for k in range(len(x) - 1)]) * sig
    assert np.allclose(y[1:] - x[:-1], expect, rtol=0, atol=1e-12)
    assert np.allclose(y[0] - x[0], expect[0], rtol=0, atol=1e-12)   # initialization mode


def test_osp_system_structures_with_sensors_shipped(fmus):
    ns = "{http://opensimulationplatform.com/MSMI/OSPSystemStructure}"
    path = BUILD_DIR / "osp" / "case2_BDSC_ESO_sensors" / "OspSystemStructure.xml"
    root = ET.parse(path).getroot()
    sims = {s.get("name"): s.get("source") for s in root.iter(f"{ns}Simulator")}
    assert (path.parent / sims["sensors"]).resolve() == (BUILD_DIR / "NavigationSensors.fmu").resolve()
    var = {(c[0].get("simulator"), c[0].get("name"), c[1].get("simulator"), c[1].get("name"))
           for c in root.iter(f"{ns}VariableConnection")}
    assert {("sensors", n + "_m", "controller", n) for n in STATE_NAMES} <= var
    groups = {(c[0].get("simulator"), c[1].get("simulator"))
              for c in root.iter(f"{ns}VariableGroupConnection")}
    assert ("plant", "sensors") in groups
    # the plant's state no longer reaches the controller directly
    plant_groups = {c[0].get("name") for c in root.iter(f"{ns}VariableGroupConnection")
                    if (c[0].get("simulator"), c[1].get("simulator")) == ("plant", "controller")}
    assert not plant_groups & {"position", "attitude", "linear_velocity", "angular_velocity"}


@pytest.mark.parametrize("tool", ["libcosim", "ecos", "fmpy"])
def test_ssp_with_sensors_runs_in_every_importer(sim, fmus, tool):
    """AUVClosedLoopSensors.ssp (defaults: a pass-through) in libcosim and ecos is the
    harness's ``jacobi`` with sensors ``delay = h``; in fmpy (every connector 0 at the
    start) its ``jacobi-zero-start`` with sensors ``delay = h``; bit for bit."""
    from harness.cosim.master import COLUMNS, CTL_NAMES, RunSpec
    from harness.cosim.ssp import SSP_SENSORS_NAME, run_ssp_ecos, run_ssp_fmpy, run_ssp_libcosim
    ssp = BUILD_DIR / SSP_SENSORS_NAME
    spec = RunSpec(case=1, T=2, h=H, scheme="jacobi", sensors={"delay": H})
    if tool == "libcosim":
        pytest.importorskip("libcosimpy")
        assert bits(run_ssp_libcosim(ssp, "case1_Proposed", 2, H).ravel()) == \
            bits(sim.run(spec).data.ravel())
    elif tool == "ecos":
        try:
            data = run_ssp_ecos(ssp, "case1_Proposed", 2, H)
        except (ImportError, OSError) as e:
            pytest.skip(f"ecos (ecospy) cannot load here: {e}")
        assert bits(data.ravel()) == bits(sim.run(spec).data[:, :len(COLUMNS)].ravel())
    else:
        res = run_ssp_fmpy(ssp, "case1_Proposed", 2, H)
        ref = sim.run(spec.with_(scheme="jacobi-zero-start"))
        ctl = np.column_stack([res[f"controller.{n}"] for n in CTL_NAMES])
        assert len(res) == len(ref.data) and bits(ctl.ravel()) == bits(ref.columns(CTL_NAMES).ravel())
        # fmpy's row k: the sensors' outputs after their step from t_k
        meas = np.column_stack([res[f"sensors.{n}"] for n in MEASURED_NAMES])
        assert bits(meas[:-1].ravel()) == bits(ref.columns(list(MEASURED_NAMES))[1:].ravel())
