"""Provenance of the committed study results: which FMU build produced them.

Each committed result under ``studies/`` records ``fmu_guids``, ``{model name: GUID}``
of the FMUs whose runs it holds. The build (``fmubuild.bundle.guid``) makes a GUID a
SHA-256 of everything the FMU carries (model description, Python code, C layer), so
the same sources give the same GUID on every build and machine, and any change of an
FMU's sources changes it. :func:`stale` compares the recorded GUIDs with a build's;
``tests/test_provenance.py`` fails when a committed result was made by other FMUs and
names the command that makes it again (:data:`COMMITTED`).

    python -m harness.studies.provenance [--fmus build]     # lists the stale results
"""
import json
import sys
from pathlib import Path

from ..facts import FMU_NAMES, GUID_COLUMNS

__all__ = ["COMMITTED", "RECORDS", "build_guids", "recorded_guids", "stale", "store_guids", "main"]

ROOT = Path(__file__).resolve().parents[2]
#: The committed results that hold runs: path (relative to the project) -> the command
#: that makes it again, and the FMUs its runs use.
COMMITTED = {
    "studies/scenarios.json": (
        "python -m harness.studies.scenarios --jobs 2 --out studies/scenarios.json",
        tuple(FMU_NAMES.values())),
    "studies/extensions_grid.json": (
        "python -m harness.studies.extensions --out studies/extensions_grid.json",
        tuple(GUID_COLUMNS)),
    "studies/extensions_mc_gs.json": (
        "auv-harness study studies/extensions_mc_gs.toml --jobs 2 --out results/studies/extensions_mc_gs "
        "&& python -m harness.studies.extensions --mc-summary results/studies/extensions_mc_gs/store "
        "gauss-seidel 200 --out studies/extensions_mc_gs.json", tuple(GUID_COLUMNS)),
    "studies/extensions_mc_jacobi.json": (
        "auv-harness study studies/extensions_mc_jacobi.toml --jobs 2 --out "
        "results/studies/extensions_mc_jacobi && python -m harness.studies.extensions --mc-summary "
        "results/studies/extensions_mc_jacobi/store jacobi 200 --out studies/extensions_mc_jacobi.json",
        tuple(GUID_COLUMNS)),
    "studies/noise_delay.json": (
        "python benchmarks/noise_delay.py --out studies/noise_delay.json", tuple(FMU_NAMES.values())),
    "studies/noise_delay_ntsmc.json": (
        "python benchmarks/noise_delay.py --methods NTSMC --out studies/noise_delay_ntsmc.json",
        tuple(FMU_NAMES.values())),
    "studies/field_mc.json": (
        "auv-harness study studies/field_mc_gs.toml --jobs 2 --out results/studies/field_mc_gs && "
        "auv-harness study studies/field_mc_jacobi.toml --jobs 2 --out results/studies/field_mc_jacobi "
        "&& python -m harness.studies.field_mc results/studies/field_mc_gs/store "
        "results/studies/field_mc_jacobi/store --out studies/field_mc.json", tuple(GUID_COLUMNS)),
    "studies/field_targets.json": (
        "python -m harness.studies.targets --jobs 2 --out studies/field_targets.json",
        tuple(FMU_NAMES.values())),
}


#: Committed records of a search (path -> the command that made it): they name the FMUs
#: that made them (``fmu_guids``) but are not remade on every FMU change (an hour of runs);
#: what they chose is held to the committed results above (the field targets, on this build).
RECORDS = {
    "studies/field_tuning_Proposed.json": (
        "python -m harness.studies.field_tune --method Proposed --param L_position=0.1:2 "
        "--param L_attitude=0.2:4 --param L_rate=0.2:3 --param L_los=1:6 --param k1=0.5:20 "
        "--param k2=0.1:10 --maxiter 0 --popsize 3 --draws 2 --jobs 2 --out studies"),
}


def build_guids(fmu_dir=None, names=tuple(FMU_NAMES.values())):
    """``{model name: GUID}`` of the FMUs ``names`` in ``fmu_dir`` (default: the build
    :func:`harness.cosim.master.find_fmus` finds); a missing FMU is left out."""
    from fmpy import read_model_description
    from ..cosim.master import find_fmus
    folder = Path(find_fmus(fmu_dir))
    return {n: read_model_description(str(folder / f"{n}.fmu")).guid for n in names
            if (folder / f"{n}.fmu").is_file()}


def store_guids(rows):
    """``{model name: GUID}`` of the loop's FMUs that produced the store ``rows``
    (dicts with the :data:`harness.facts.GUID_COLUMNS`).

    Raises
    ------
    ValueError
        if the rows come from more than one build (a mixed store proves nothing).
    """
    out = {}
    for name, col in GUID_COLUMNS.items():
        seen = {r.get(col) for r in rows}
        if len(seen) != 1 or None in seen:
            raise ValueError(f"the store's rows name {len(seen)} GUIDs of {name} ({col}): "
                             f"{sorted(map(str, seen))}; rerun the study with one build")
        out[name] = seen.pop()
    return out


def recorded_guids(path):
    """The ``fmu_guids`` a committed result records ({} when it records none)."""
    return json.loads(Path(path).read_text(encoding="utf-8")).get("fmu_guids") or {}


def stale(fmu_dir=None, root=ROOT):
    """``[(path, why, command)]``: the committed results the build ``fmu_dir`` did not make."""
    current = build_guids(fmu_dir)
    out = []
    for rel, (command, names) in COMMITTED.items():
        path = Path(root) / rel
        if not path.is_file():
            out.append((rel, "missing", command))
            continue
        got = recorded_guids(path)
        if not got:
            out.append((rel, "records no fmu_guids", command))
            continue
        diff = [f"{n} {got.get(n)} != {current.get(n)}" for n in names if got.get(n) != current.get(n)]
        if diff:
            out.append((rel, "made by other FMUs: " + "; ".join(diff), command))
    return out


def main(argv=None):
    import argparse
    ap = argparse.ArgumentParser(prog="python -m harness.studies.provenance",
                                 description="list the committed study results the build did not make")
    ap.add_argument("--fmus", default=None, help="folder of the built FMUs (default: build)")
    args = ap.parse_args(argv)
    bad = stale(args.fmus)
    for rel, why, command in bad:
        print(f"{rel}: {why}\n    make it again: {command}")
    current = build_guids(args.fmus)
    for rel in RECORDS:
        got = recorded_guids(ROOT / rel) if (ROOT / rel).is_file() else {}
        same = got and all(current.get(n) == g for n, g in got.items())
        print(f"{rel}: a record, made by {'this build' if same else 'other FMUs (not remade)'}")
    if not bad:
        print(f"{len(COMMITTED)} committed results: made by this build")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
