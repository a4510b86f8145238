"""The committed study results carry the GUIDs of the FMUs that made them, and those
are the GUIDs of the FMUs the current sources build (``harness.studies.provenance``)."""
import json

import pytest

from harness.facts import FMU_NAMES, GUID_COLUMNS
from harness.studies import provenance

ROOT = provenance.ROOT


def test_committed_results_were_made_by_this_build(fmus):
    bad = provenance.stale(fmus["AUVController"].parent)
    assert not bad, "committed results not made by the FMUs of these sources:\n" + "\n".join(
        f"{rel}: {why}\n    make it again: {cmd}" for rel, why, cmd in bad)


def test_every_committed_result_with_runs_is_listed():
    """A JSON under studies/ with result rows is under provenance's watch."""
    for path in sorted((ROOT / "studies").glob("*.json")):
        doc = json.loads(path.read_text(encoding="utf-8"))
        if "rows" in doc or "runs" in doc:
            rel = path.relative_to(ROOT).as_posix()
            assert rel in provenance.COMMITTED or rel in provenance.RECORDS, path


def test_records_name_the_fmus_that_made_them():
    """A record of a search is not remade on every FMU change, but it names its FMUs."""
    for rel in provenance.RECORDS:
        guids = provenance.recorded_guids(ROOT / rel)
        assert set(guids) == set(GUID_COLUMNS) and all(g.startswith("{") for g in guids.values()), rel


def _doc(root, rel, guids):
    path = root / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"fmu_guids": guids, "rows": []}), encoding="utf-8")


def test_a_result_of_another_build_is_stale(tmp_path, fmus):
    """The check can fail: one GUID changed, one file without GUIDs, one missing."""
    current = provenance.build_guids(fmus["AUVController"].parent)
    assert set(current) == set(FMU_NAMES.values())
    rels = list(provenance.COMMITTED)
    _doc(tmp_path, rels[0], current)
    _doc(tmp_path, rels[1], {**current, FMU_NAMES["controller"]: "{00000000-0000-0000-0000-000000000000}"})
    _doc(tmp_path, rels[2], {})
    got = {rel: why for rel, why, _ in provenance.stale(fmus["AUVController"].parent, tmp_path)}
    assert rels[0] not in got
    assert got[rels[1]].startswith("made by other FMUs: AUVController {00000000")
    assert got[rels[2]] == "records no fmu_guids"
    assert all(got[rel] == "missing" for rel in rels[3:])


def test_store_guids_refuses_a_store_of_two_builds():
    row = {col: f"{{{name}}}" for name, col in GUID_COLUMNS.items()}
    assert provenance.store_guids([row, dict(row)]) == {n: f"{{{n}}}" for n in GUID_COLUMNS}
    with pytest.raises(ValueError, match="guid_controller"):
        provenance.store_guids([row, {**row, "guid_controller": "{other}"}])


def test_guids_are_a_hash_of_the_sources(fmus):
    """The GUID the build writes is fmubuild's hash of the sources, recomputed here without
    building: the same sources give the same GUID on every build, so a recorded GUID names
    the sources that made a result."""
    from fmubuild.bundle import bundle_files, guid
    from fmubuild.model_description import initial_dependencies
    from fmubuild.specs import FMUS, load_adapter
    built = provenance.build_guids(fmus["AUVController"].parent)
    for spec in FMUS:
        deps = initial_dependencies(spec, load_adapter(spec).initial_outputs, spec.params_cls)
        assert guid(spec, deps, bundle_files(spec)) == built[spec.name], spec.name


def test_a_monte_carlo_summary_records_the_guids_of_its_store(fmus, tmp_path):
    """End to end: a small Monte Carlo study, then its summary (the command that writes
    studies/extensions_mc_*.json) names the GUIDs of the FMUs its store's rows came from."""
    import subprocess
    import sys
    (tmp_path / "mc.toml").write_text(
        'name = "mc"\ncases = [1]\nmethods = ["Proposed"]\nT = 2.0\n'
        '[monte_carlo]\nsamples = 2\nseed = 1\n[monte_carlo.parameters]\n'
        '"plant.m1" = { relative = 0.1 }\n', encoding="utf-8")
    fdir = str(fmus["AUVController"].parent)
    run = [sys.executable, "-m", "harness", "study", str(tmp_path / "mc.toml"), "--jobs", "1",
           "--fmus", fdir, "--out", str(tmp_path / "mc"), "--no-figures", "--no-progress"]
    p = subprocess.run(run, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-2000:]
    out = tmp_path / "mc.json"
    p = subprocess.run([sys.executable, "-m", "harness.studies.extensions", "--mc-summary",
                        str(tmp_path / "mc" / "store"), "gauss-seidel", "2", "--out", str(out)],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-2000:]
    doc = json.loads(out.read_text())
    assert doc["runs"] == 2
    assert doc["fmu_guids"] == provenance.build_guids(fdir, tuple(GUID_COLUMNS))
