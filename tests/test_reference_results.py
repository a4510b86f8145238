"""Self-checking FMUs: each FMU's reference result (``extra/org.fmi-standard.fmi-ls-ref/``,
recorded by build_fmu.py, see harness/refresults.py), replayed through fmpy,
and the external-dependencies note."""
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.util import read_csv

from harness.master import CTL_NAMES, CoSimulation, RunSpec
from harness.refresults import LS_REF, MODELS, STEP, STOP_TIME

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


@pytest.mark.parametrize("model", MODELS)
def test_reference_result_replays_in_fmpy(fmus, tmp_path, model):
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
    if model in ("AUVController", "AUVPlant"):
        assert files["input"].name == f"{model}_in.csv"
        signals = read_csv(str(files["input"]))
        assert list(signals.dtype.names) == ["time"] + inputs
    else:
        assert "input" not in files
    res = simulate_fmu(str(fmus[model]), stop_time=STOP_TIME, output_interval=STEP, input=signals,
                       output=outputs)
    assert len(res) == len(ref)
    worst = max(float(np.max(np.abs(res[n] - ref[n]))) for n in ["time"] + outputs)
    print(f"{model}: replay vs reference, max abs difference {worst:.3g}")
    assert worst <= TOL
    # the reference is not trivial: outputs move
    assert any(np.ptp(ref[n]) > 0.1 for n in outputs)


def test_controller_reference_is_the_closed_loop(fmus, tmp_path):
    """The controller's reference output, replayed from the recorded inputs,
    reproduces the closed loop it was recorded from (row k+1 of fmpy = the
    command of the loop's step from t_k). Not bit for bit: fmpy's simulate_fmu
    steps with h_k = (k+1)*0.01 - k*0.01, which differs from 0.01 in the last
    bits (the harness passes h itself); the law turns that into at most ~2e-10
    over 10 s (measured 1.97e-10 N in X, M, N)."""
    ref = read_csv(str(_manifest(_extract(fmus["AUVController"], tmp_path))["result"]))
    with CoSimulation(Path(fmus["AUVController"]).parent) as sim:
        loop = sim.run(RunSpec(case=1, method="Proposed", T=STOP_TIME, h=STEP))
    got = np.column_stack([ref[n] for n in CTL_NAMES])[1:]
    diff = float(np.max(np.abs(got - loop.columns(CTL_NAMES))))
    print(f"controller reference vs closed loop: max abs difference {diff:.3g}")
    assert diff <= 1e-8
    first = int(np.argmax(np.max(np.abs(got - loop.columns(CTL_NAMES)), axis=1) > 0))
    h = np.diff(ref["time"])
    assert first > 0 and h[first] != STEP     # the first differing step is one with h_k != h


@pytest.mark.parametrize("model", MODELS)
def test_external_dependencies_note(fmus, model):
    with zipfile.ZipFile(fmus[model]) as z:
        text = z.read("documentation/externalDependencies.txt").decode()
    import build_fmu
    assert f"CPython {build_fmu.PYTHON_RANGE_TEXT}" in text and "libpython" in text
    assert "AUVFMU_LIBPYTHON" in text and "AUVFMU_PYTHONHOME" in text
    assert "linux64" in text and model in text
