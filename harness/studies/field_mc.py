"""The Monte Carlo field target (SPEC 6.4): the field configuration over 200 draws of the
plant, the current, the noise and the delay, per case and stepping order.

    auv-harness study studies/field_mc_gs.toml --jobs 2 --out results/studies/field_mc_gs
    auv-harness study studies/field_mc_jacobi.toml --jobs 2 --out results/studies/field_mc_jacobi
    python -m harness.studies.field_mc results/studies/field_mc_gs/store \\
        results/studies/field_mc_jacobi/store --out studies/field_mc.json

A run *converges* when it finished ``ok`` with a final-window mean error of at most
:data:`THRESHOLD` [m]; the target is met for a case and stepping order when at least
:data:`SHARE` of its runs converge. :func:`summary` counts them over the rows of the
studies' Parquet stores (:func:`read_rows`) and lists every run that does not converge (its
draw, status and error).
"""
import json
import sys
from pathlib import Path

from ..facts import GUID_COLUMNS

__all__ = ["THRESHOLD", "SHARE", "read_rows", "summary", "main"]

#: Final-window mean error [m] a converged run stays within.
THRESHOLD = 0.2
#: Share of converged runs the target asks for, per case and stepping order.
SHARE = 0.95
COLUMNS = ("case", "method", "status", "reason", "values", "final_mae_20s")


def read_rows(stores):
    """The rows of the Parquet ``stores`` (:func:`harness.studies.store.read_store`) with
    the columns :func:`summary` reads, ``scheme`` taken from each run's specification."""
    from .store import read_store
    rows = []
    for store in stores:
        for r in read_store(store, [*COLUMNS, "spec", *GUID_COLUMNS.values()]).to_pylist():
            r["scheme"] = json.loads(r.pop("spec"))["scheme"]
            rows.append(r)
    return rows


def summary(rows):
    """``{"by": {scheme: {case: counts}}, "not_converged": [...], "fmu_guids": {...}}`` of
    Monte Carlo rows (dicts with ``case scheme status reason values final_mae_20s`` and the
    GUID columns; :func:`read_rows`).

    Counts per scheme and case: ``n``, ``converged``, ``share``, ``pass`` (share >=
    :data:`SHARE`), ``worst`` final-window error of the runs that finished (not
    ``failed``) and the count of each status.

    Raises
    ------
    ValueError
        if the rows were made by more than one build.
    """
    from .provenance import store_guids
    guids = store_guids(rows)
    by, bad = {}, []
    for r in rows:
        c = by.setdefault(r["scheme"], {}).setdefault(str(r["case"]), {
            "n": 0, "converged": 0, "worst": 0.0, "status": {}})
        c["n"] += 1
        c["status"][r["status"]] = c["status"].get(r["status"], 0) + 1
        err = r["final_mae_20s"]
        ok = r["status"] == "ok" and err is not None and err <= THRESHOLD
        c["converged"] += ok
        if err is not None and r["status"] != "failed":
            c["worst"] = max(c["worst"], float(err))
        if not ok:
            bad.append({k: r[k] for k in ("scheme", *COLUMNS)})
    for cases in by.values():
        for c in cases.values():
            c["share"] = c["converged"] / c["n"]
            c["pass"] = c["share"] >= SHARE
    bad.sort(key=lambda b: (b["scheme"], b["case"], -(b["final_mae_20s"] or 0.0)))
    return {"what": "field Monte Carlo (harness.studies.field_mc)", "threshold_m": THRESHOLD,
            "share": SHARE, "fmu_guids": guids, "runs": len(rows), "by": by,
            "not_converged": bad}


def main(argv=None):
    import argparse
    ap = argparse.ArgumentParser(prog="python -m harness.studies.field_mc",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("stores", nargs="+", help="the Parquet stores of the studies")
    ap.add_argument("--out", default=None, help="write the summary (JSON) here")
    args = ap.parse_args(argv)
    try:
        doc = summary(read_rows(args.stores))
    except (ValueError, OSError) as e:
        print(f"field_mc: {e}", file=sys.stderr)
        return 1
    for scheme, cases in doc["by"].items():
        for case, c in cases.items():
            print(f"  {scheme:12} case {case}: {c['converged']}/{c['n']} converge "
                  f"({100 * c['share']:.1f} %, target {100 * SHARE:.0f} %) "
                  f"{'pass' if c['pass'] else 'MISS'}; worst {c['worst']:.3f} m; {c['status']}")
    if args.out:
        Path(args.out).write_text(json.dumps(doc, indent=1, default=float) + "\n", encoding="utf-8")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
