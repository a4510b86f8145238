"""Self-checking FMUs: each FMU's reference result (``extra/org.fmi-standard.fmi-ls-ref/``,
recorded after the build by harness/cosim/postbuild.py, see harness/cosim/refresults.py), replayed through fmpy and checked
against the pinned golden traces of tests/golden/ (not against a fresh run of the same
build), and the external-dependencies note."""
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.util import read_csv

from harness.cosim import golden
from harness.cases import STATE_NAMES
from harness.cosim.master import CTL_NAMES
from harness.cosim.refresults import LS_REF, MODELS, STEP, STOP_TIME

FMI_LS = "{http://fmi-standard.org/fmi-ls-manifest}"
TOL = 1e-12


def _extract(fmu, tmp_path):
    with zipfile.ZipFile(fmu) as z:
        names = [n for n in z.namelist() if n.startswith(LS_REF + "/")]
        z.extractall(tmp_path, names)
    return tmp_path / LS_REF


def _manifest(folder):
    root = ET.parse(folder / "fmi-ls-manifest.xml").getroot()
    assert root.tag == "fmiReferences"
    assert root.get(f"{FMI_LS}fmi-ls-name") == "org.fmi-standard.fmi-ls-ref"
    assert root.get(f"{FMI_LS}fmi-ls-version") and root.get(f"{FMI_LS}fmi-ls-description")
    return {r.get("role"): folder / r.get("source") for r in root.iter("Related")}


def test_manifest_attributes_validate_against_fmi3_manifest_schema(fmus, tmp_path):
    """The root's fmi-ls attributes against fmpy's fmi3LayeredStandardManifest.xsd
    (through a one-element wrapper schema for ``fmiReferences``)."""
    from lxml import etree
    xsd = Path(fmpy.__file__).parent / "schema" / "fmi3" / "fmi3LayeredStandardManifest.xsd"
    wrapper = tmp_path / "refs.xsd"
    wrapper.write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
<xs:schema xmlns:xs="http://www.w3.org/2001/XMLSchema"
           xmlns:fmi-ls="http://fmi-standard.org/fmi-ls-manifest">
  <xs:import namespace="http://fmi-standard.org/fmi-ls-manifest" schemaLocation="{xsd.as_uri()}"/>
  <xs:element name="fmiReferences">
    <xs:complexType>
      <xs:sequence>
        <xs:element name="Related" maxOccurs="unbounded">
          <xs:complexType>
            <xs:attribute name="type" use="required"/>
            <xs:attribute name="source" use="required"/>
            <xs:attribute name="role" use="required"/>
            <xs:attribute name="description"/>
          </xs:complexType>
        </xs:element>
      </xs:sequence>
      <xs:attributeGroup ref="fmi-ls:ALayeredStandardManifest"/>
    </xs:complexType>
  </xs:element>
</xs:schema>
""")
    schema = etree.XMLSchema(file=str(wrapper))
    for model in MODELS:
        with zipfile.ZipFile(fmus[model]) as z:
            doc = etree.fromstring(z.read(f"{LS_REF}/fmi-ls-manifest.xml"))
        assert schema.validate(doc), (model, schema.error_log)


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("model", MODELS)
def test_reference_result_replays_in_fmpy(fmus, fmus3, tmp_path, model, fmi):
    """Each FMU's reference result, replayed by fmpy from its own reference inputs; the
    FMI 3.0 FMU's own files (recorded by running the FMI 3.0 FMUs) are replayed in it."""
    fmus = fmus if fmi == 2 else fmus3
    folder = _extract(fmus[model], tmp_path)
    files = _manifest(folder)
    assert files["result"].name == f"{model}_out.csv"
    md = read_model_description(str(fmus[model]))
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    ref = read_csv(str(files["result"]))
    assert list(ref.dtype.names) == ["time"] + outputs
    assert len(ref) == round(STOP_TIME / STEP) + 1 and ref["time"][-1] == pytest.approx(STOP_TIME)
    signals = None
    if model in ("AUVController", "AUVPlant", "NavigationSensors"):
        assert files["input"].name == f"{model}_in.csv"
        signals = read_csv(str(files["input"]))
        assert list(signals.dtype.names) == ["time"] + inputs
    else:
        assert "input" not in files
    res = simulate_fmu(str(fmus[model]), stop_time=STOP_TIME, output_interval=STEP, input=signals,
                       output=outputs, fmi_type="CoSimulation")
    assert len(res) == len(ref)
    worst = max(float(np.max(np.abs(res[n] - ref[n]))) for n in ["time"] + outputs)
    print(f"{model}: replay vs reference, max abs difference {worst:.3g}")
    assert worst <= TOL
    # the reference is not trivial: outputs move
    assert any(np.ptp(ref[n]) > 0.1 for n in outputs)


@pytest.mark.parametrize("model", MODELS)
def test_fmi3_reference_files_equal_fmi2(fmus, fmus3, model):
    """The FMI 3.0 FMUs' reference files, recorded by running the FMI 3.0 FMUs, are the
    FMI 2.0 FMUs' byte for byte (and those are pinned to tests/golden/ below)."""
    with zipfile.ZipFile(fmus[model]) as a, zipfile.ZipFile(fmus3[model]) as b:
        names = sorted(n for n in a.namelist() if n.startswith(LS_REF + "/"))
        assert names and names == sorted(n for n in b.namelist() if n.startswith(LS_REF + "/"))
        for n in names:
            assert a.read(n) == b.read(n), n


def _golden_rows(name, t_max):
    """Rows of golden trace ``name`` (tests/golden/) with ``t < t_max``: (steps k, trace)."""
    g = golden.read(golden.GOLDEN_DIR / f"{name}.csv")
    keep = g.column("time") < t_max - 1e-9
    return g.header["k"][keep], g.data[keep], g.columns


def test_controller_inputs_are_the_golden_closed_loop(fmus, tmp_path):
    """``AUVController_in.csv`` at the golden's sampled steps equals the pinned case-1
    Proposed trace (measured state at t_k), bit for bit."""
    signals = read_csv(str(_manifest(_extract(fmus["AUVController"], tmp_path))["input"]))
    k, rows, cols = _golden_rows("case1_Proposed", STOP_TIME)
    assert len(signals) == round(STOP_TIME / STEP) and len(k) == 100
    for n in ("time",) + STATE_NAMES:
        assert np.array_equal(signals[n][k], rows[:, cols.index(n)]), n


def test_plant_reference_matches_golden(fmus, tmp_path):
    """``AUVPlant_in.csv`` carries the golden case-1 Proposed command and
    ``AUVPlant_out.csv`` equals the pinned plant reference, bit for bit."""
    files = _manifest(_extract(fmus["AUVPlant"], tmp_path))
    signals = read_csv(str(files["input"]))
    k, rows, cols = _golden_rows("case1_Proposed", STOP_TIME)
    for n in ("time", "X", "M", "N"):
        assert np.array_equal(signals[n][k], rows[:, cols.index(n)]), n
    ref = read_csv(str(files["result"]))
    g = golden.read(golden.GOLDEN_DIR / f"{golden.PLANT_REFERENCE}.csv")
    assert g.header["k"][-1] == len(ref) - 1
    for n in g.columns:
        assert np.array_equal(ref[n][g.header["k"]], g.column(n)), n


def test_controller_reference_output_is_the_golden_closed_loop(fmus, tmp_path):
    """``AUVController_out.csv`` (fmpy.simulate_fmu replaying the recorded inputs)
    against the pinned case-1 Proposed trace: row k+1 of fmpy is the command of the
    loop's step from t_k, row 0 the output of initialization mode (= tau_0, which the
    first doStep recomputes). Bit for bit up to the first step where fmpy's step
    h_k = t_{k+1} - t_k differs from 0.01 in the last bits (the harness passes h
    itself); after it within 1e-8 (the law turns the step jitter into ~2e-10 N over
    10 s)."""
    ref = read_csv(str(_manifest(_extract(fmus["AUVController"], tmp_path))["result"]))
    k, rows, cols = _golden_rows("case1_Proposed", STOP_TIME)
    names = [n for n in CTL_NAMES if n in cols]
    assert names == ["X", "M", "N", "tau_du_hat", "tau_dq_hat", "tau_dr_hat"]
    want = rows[:, [cols.index(n) for n in names]]
    got = np.column_stack([ref[n] for n in names])
    assert np.array_equal(got[0], want[0])                 # initialization mode: tau_0
    diff = np.max(np.abs(got[k + 1] - want), axis=1)
    h = np.diff(ref["time"])
    jitter = int(np.argmax(h != STEP))                     # doStep index of the first h_k != h
    assert jitter > 0 and h[jitter] != STEP
    exact = k < jitter
    assert exact.any() and np.all(diff[exact] == 0.0), diff[exact].max()
    print(f"controller reference vs golden: max abs difference {diff.max():.3g} "
          f"(exact before step {jitter})")
    assert diff.max() <= 1e-8
    assert np.ptp(want[:, 0]) > 100.0                       # the command moves


def test_sensor_reference_is_the_golden_state_passed_through(fmus, tmp_path):
    """``NavigationSensors_in.csv`` is the pinned case-1 Proposed state at the golden's
    steps, and ``NavigationSensors_out.csv`` (defaults: a pass-through) is that input,
    bit for bit: row 0 from initialization mode, row k+1 from ``doStep(t_k)``."""
    files = _manifest(_extract(fmus["NavigationSensors"], tmp_path))
    signals, ref = read_csv(str(files["input"])), read_csv(str(files["result"]))
    k, rows, cols = _golden_rows("case1_Proposed", STOP_TIME)
    for n in ("time",) + STATE_NAMES:
        assert np.array_equal(signals[n][k], rows[:, cols.index(n)]), n
    for n in STATE_NAMES:
        assert np.array_equal(ref[n + "_m"][1:], signals[n]), n
        assert ref[n + "_m"][0] == signals[n][0], n


def test_trajectory_reference_is_eq_44(fmus, tmp_path):
    """``ReferenceTrajectory_out.csv`` against eq. (44) of the paper, typed here."""
    ref = read_csv(str(_manifest(_extract(fmus["ReferenceTrajectory"], tmp_path))["result"]))
    t = ref["time"]
    want = {"x_r": 40 * np.sin(0.05 * t), "y_r": 40 * np.cos(0.05 * t), "z_r": 10 * np.sin(0.1 * t),
            "xd_r": 2 * np.cos(0.05 * t), "yd_r": -2 * np.sin(0.05 * t), "zd_r": np.cos(0.1 * t),
            "xdd_r": -0.1 * np.sin(0.05 * t), "ydd_r": -0.1 * np.cos(0.05 * t),
            "zdd_r": -0.1 * np.sin(0.1 * t)}
    for n, w in want.items():
        assert np.max(np.abs(ref[n] - w)) <= 1e-12, n


@pytest.mark.parametrize("model", MODELS)
def test_external_dependencies_note(fmus, model):
    with zipfile.ZipFile(fmus[model]) as z:
        text = z.read("documentation/externalDependencies.txt").decode()
    import fmubuild
    assert f"CPython {fmubuild.PYTHON_RANGE_TEXT}" in text and "libpython" in text
    assert "AUVFMU_LIBPYTHON" in text and "AUVFMU_PYTHONHOME" in text
    assert "linux64" in text and model in text
