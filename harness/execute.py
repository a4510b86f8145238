"""Running a study on dask.distributed, with results in the Parquet store.

:func:`run_study` plans the runs of a :class:`harness.study.Study`, skips the
run ids already in the store, and runs the rest: on a LocalCluster of worker
processes (``jobs``, default: CPU count), on an existing cluster
(``scheduler="tcp://host:port"``), or in this process (``jobs=1``). Each worker
process loads the three FMUs once and resets them between runs
(:func:`harness.studies.simulate`). Results are appended to the store as they
arrive, so a killed worker (dask reruns its tasks elsewhere) or an interrupted
client (rerun the study: finished ids are skipped) loses nothing and stores
nothing twice. A run that diverges, or fails (an FMU error, or a worker that
died on it repeatedly), is stored with its reason.

Each row records the GUIDs of the FMUs that made it (:data:`harness.store.GUID_COLUMNS`).
A rerun with other FMUs (rebuilt from changed sources) recomputes the runs stored by
another build, and a rerun retries ``failed`` rows; the new rows supersede the old
ones (:func:`harness.store.store_state`), and :func:`run_study` says so in one line.
"""
import contextlib
import json
import os
import sys
import time
from pathlib import Path

from .store import GUID_COLUMNS, Store, classify, flat_metrics, fmu_guids, store_state
from .study import canonical_spec, plan_runs

__all__ = ["evaluate", "connect", "run_study", "run_specs", "study_dir"]


def evaluate(spec, fmu_dir):
    """Run ``spec`` in this process (its cached FMUs); returns ``(status, reason, metrics)``.

    Never raises for a run that diverges or an FMU that rejects the run: the
    failure is the result (``status = 'failed'``). After an FMU error the
    process's FMU instances are dropped and reloaded for the next run.
    """
    from . import studies
    try:
        m, _ = studies.simulate(spec, fmu_dir)
    except Exception as e:  # FMUError, or anything an FMU did to the host
        studies._SIMS.pop(str(Path(fmu_dir).resolve()), None)
        text = " ".join(str(e).split())
        return "failed", f"{type(e).__name__}: {text[:500]}", {}
    status, reason = classify(m)
    return status, reason, flat_metrics(m)


def _loaded_guids(fmu_dir):
    """GUIDs of the FMUs this process's cached simulation loaded ({} if none is loaded)."""
    from . import studies
    sim = studies._SIMS.get(str(Path(fmu_dir).resolve()))
    if sim is None:
        return {}
    slaves = {"AUVController": sim.ctl, "AUVPlant": sim.plant, "ReferenceTrajectory": sim.traj}
    return {col: slaves[name].md.guid for name, col in GUID_COLUMNS.items()}


def _task(spec, fmu_dir):
    guids = _loaded_guids(fmu_dir)      # before evaluate: an FMU error drops the simulation
    status, reason, flat = evaluate(spec, fmu_dir)
    guids = guids or _loaded_guids(fmu_dir)
    return {"status": status, "reason": reason, "worker_pid": os.getpid(), **flat, **guids}


def study_dir(study, out=None):
    """Default output folder of a study: ``results/studies/<name>``."""
    return Path(out) if out else Path("results") / "studies" / study.name


@contextlib.contextmanager
def connect(jobs=None, scheduler=None):
    """A dask ``Client``: to ``scheduler`` if given, else to a new LocalCluster of
    ``jobs`` single-threaded worker processes (no dashboard). Closed on exit."""
    from dask.distributed import Client, LocalCluster
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=jobs or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, host="127.0.0.1", dashboard_address=None,
                               silence_logs=40)
    client = Client(cluster if cluster is not None else scheduler)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_specs(items, fmu_dir, client=None, progress=True, desc="runs", on_result=None):
    """Run ``items = [(key, spec)]``; calls ``on_result(key, row)`` as each finishes, in
    completion order, and returns ``{key: row}``. ``client=None`` runs in this process.
    A task whose worker died too often is a ``failed`` row, not an exception."""
    from tqdm import tqdm
    fdir = str(Path(fmu_dir).resolve())
    out = {}
    bar = tqdm(total=len(items), desc=desc, unit="run", disable=not progress or not items,
               dynamic_ncols=True)

    def done(key, row):
        out[key] = row
        if on_result is not None:
            on_result(key, row)
        bar.update()

    try:
        if client is None:
            for key, spec in items:
                done(key, _task(spec, fdir))
            return out
        from dask.distributed import as_completed
        futures = {}
        for key, spec in items:
            f = client.submit(_task, spec, fdir, key=f"run-{key}", pure=False, retries=0)
            futures[f.key] = (key, f)
        try:
            for fut in as_completed([f for _, f in futures.values()]):
                key = futures[fut.key][0]
                try:
                    row = fut.result()
                except Exception as e:  # KilledWorker after repeated worker deaths, ...
                    row = {"status": "failed", "reason": f"{type(e).__name__}: "
                           + " ".join(str(e).split())[:500]}
                done(key, row)
                fut.release()
        finally:
            client.cancel([f for _, f in futures.values()])
    finally:
        bar.close()
    return out


def _param_columns(values):
    return {f"p:{k}": v for k, v in values.items()}


def run_study(study, out=None, fmu_dir="build", jobs=None, scheduler=None, progress=True,
              client=None, batch=32, interval=2.0):
    """Run every run of ``study`` not yet in the store ``<out>/store`` for these FMUs:
    runs stored by another FMU build (other GUIDs) and ``failed`` runs are run again,
    with one line on stderr saying how many.

    Parameters
    ----------
    study : harness.study.Study
    out : str or Path, optional
        Study folder (default ``results/studies/<name>``); the store is ``out/store``.
    jobs : int, optional
        LocalCluster worker processes (default: CPU count); 1 runs in this process.
    scheduler : str, optional
        Address of an existing dask scheduler (``tcp://127.0.0.1:8786``).
    client : dask.distributed.Client, optional
        Use this client (overrides ``jobs`` and ``scheduler``).

    Returns
    -------
    dict
        ``planned``, ``skipped``, ``ran``, ``recomputed_other_build`` (runs stored by
        FMUs with other GUIDs, run again), ``retried_failed`` (``failed`` rows run
        again), ``wall_time_s``, ``runs_per_s``, ``store``, and ``status`` counts of
        the runs made now.
    """
    out = study_dir(study, out)
    runs = plan_runs(study, fmu_dir)
    store_path = out / "store"
    guids = fmu_guids(fmu_dir)
    state = store_state(store_path, guids)
    todo = [r for r in runs if r.run_id not in state["done"]]
    planned = {r.run_id for r in runs}
    rebuilt, failed = planned & state["other_build"], planned & state["failed"]
    if rebuilt or failed:
        parts = ([f"{len(rebuilt)} stored by other FMU builds (their GUIDs differ from "
                  f"{fmu_dir}'s)"] if rebuilt else []) + ([f"{len(failed)} failed"] if failed else [])
        print(f"{study.name}: recomputing {' and '.join(parts)} of {len(runs)} planned runs; "
              "the new rows supersede the old", file=sys.stderr)
    out.mkdir(parents=True, exist_ok=True)
    (out / "study.json").write_text(json.dumps(
        {"name": study.name, "description": study.description, "cases": study.cases,
         "methods": study.methods, "presets": study.presets, "h": study.h, "T": study.T,
         "fixed": study.fixed, "grid": study.grid, "samples": study.samples, "seed": study.seed,
         "draws": study.draws, "planned": len(runs)}, indent=1), encoding="utf-8")
    by_id = {r.run_id: r for r in todo}
    store = Store(store_path, batch=batch, interval=interval)
    counts = {}

    def on_result(rid, row):
        r = by_id[rid]
        s = r.spec
        counts[row["status"]] = counts.get(row["status"], 0) + 1
        row = {**guids, **row}    # the worker's own GUIDs when it reported them
        store.add({"run_id": rid, "study": study.name, "status": row.pop("status"),
                   "reason": row.pop("reason"), "case": s.case, "method": s.method,
                   "preset": s.preset, "h": s.h, "T": s.end_time, "sample": r.sample,
                   "spec": canonical_spec(s), "values": json.dumps(r.values, sort_keys=True),
                   **_param_columns(r.values), **row})

    t0 = time.perf_counter()
    items = [(r.run_id, r.spec) for r in todo]
    try:
        if client is not None or not items:
            run_specs(items, fmu_dir, client, progress, study.name, on_result)
        elif scheduler is None and jobs == 1:
            run_specs(items, fmu_dir, None, progress, study.name, on_result)
        else:
            with connect(min(jobs or os.cpu_count() or 1, len(items)), scheduler) as c:
                run_specs(items, fmu_dir, c, progress, study.name, on_result)
    finally:
        store.close()
    wall = time.perf_counter() - t0
    ran = sum(counts.values())
    return {"planned": len(runs), "skipped": len(runs) - len(todo), "ran": ran,
            "recomputed_other_build": len(rebuilt), "retried_failed": len(failed),
            "wall_time_s": wall, "runs_per_s": ran / wall if wall > 0 and ran else 0.0,
            "store": str(store_path), "status": counts}
