"""Running many co-simulations: one executor for ``paper``, ``study`` and ``tune``, on
dask.distributed or in this process, and the study's runs in the Parquet store.

:func:`run_tasks` is the executor: it maps a task over items, in this process or on
a dask cluster (:func:`connect`), and turns a task whose worker died too often into
an error result (or an exception, as the caller asks). :func:`run_many` runs
:class:`harness.cosim.master.RunSpec` s for their metrics and time series (``paper``,
:mod:`examples`); :func:`run_specs` runs them for the flat rows of the store
(``study``, ``tune``).

:func:`run_study` plans the runs of a :class:`harness.studies.study.Study`, skips the
run ids already in the store, and runs the rest: on a LocalCluster of worker
processes (``jobs``, default: CPU count), on an existing cluster
(``scheduler="tcp://host:port"``), or in this process (``jobs=1``). Each worker
process loads the three FMUs once and resets them between runs
(:func:`harness.studies.execute.simulate`). Results are appended to the store as they
arrive, so a killed worker (dask reruns its tasks elsewhere) or an interrupted
client (rerun the study: finished ids are skipped) loses nothing and stores
nothing twice. A run that diverges, or fails (an FMU error, or a worker that
died on it repeatedly), is stored with its reason.

Each row records the GUIDs of the FMUs that made it (:data:`harness.studies.store.GUID_COLUMNS`).
A rerun with other FMUs (rebuilt from changed sources) recomputes the runs stored by
another build, and a rerun retries ``failed`` rows; the new rows supersede the old
ones (:func:`harness.studies.store.store_state`), and :func:`run_study` says so in one line.
"""
import contextlib
import json
import os
import sys
import time
from pathlib import Path

from ..cosim.master import CoSimulation
from ..facts import FMU_ROLES
from ..metrics import run_metrics
from .store import GUID_COLUMNS, Store, classify, compact, flat_metrics, fmu_guids, store_state
from .study import canonical_spec, plan_runs

__all__ = ["simulate", "evaluate", "connect", "run_tasks", "run_many", "run_specs", "run_study",
           "study_dir", "RunFailed"]

#: This process's simulations, one per FMU folder (a worker loads the FMUs once).
_SIMS = {}


class RunFailed(RuntimeError):
    """A run of :func:`run_many` could not be made (its worker died repeatedly)."""


def simulate(spec, fmu_dir, csv_path=None, keep_series=False):
    """Run one spec with this process's cached :class:`CoSimulation`.

    Returns ``(metrics, result or None)``; writes the CSV when ``csv_path`` is given.
    """
    key = str(Path(fmu_dir).resolve())
    sim = _SIMS.get(key)
    if sim is None:
        sim = _SIMS[key] = CoSimulation(key)
    result = sim.run(spec)
    metrics = run_metrics(result)
    if csv_path:
        result.write_csv(csv_path)
        metrics["csv"] = str(csv_path)
    metrics["fmu_messages"] = [list(m) for m in result.messages[:20]]
    return metrics, (result if keep_series else None)


def evaluate(spec, fmu_dir):
    """Run ``spec`` in this process (its cached FMUs); returns ``(status, reason, metrics)``.

    Never raises for a run that diverges or an FMU that rejects the run: the
    failure is the result (``status = 'failed'``). After an FMU error the
    process's FMU instances are dropped and reloaded for the next run.
    """
    try:
        m, _ = simulate(spec, fmu_dir)
    except Exception as e:  # FMUError, or anything an FMU did to the host
        _SIMS.pop(str(Path(fmu_dir).resolve()), None)
        text = " ".join(str(e).split())
        return "failed", f"{type(e).__name__}: {text[:500]}", {}
    status, reason = classify(m)
    return status, reason, flat_metrics(m)


def _loaded_guids(fmu_dir):
    """GUIDs of the FMUs this process's cached simulation loaded ({} if none is loaded)."""
    sim = _SIMS.get(str(Path(fmu_dir).resolve()))
    if sim is None:
        return {}
    slaves = {"controller": sim.ctl, "plant": sim.plant, "trajectory": sim.traj}
    return {col: slaves[FMU_ROLES[name]].md.guid for name, col in GUID_COLUMNS.items()}


def _task(spec, fmu_dir):
    guids = _loaded_guids(fmu_dir)      # before evaluate: an FMU error drops the simulation
    status, reason, flat = evaluate(spec, fmu_dir)
    guids = guids or _loaded_guids(fmu_dir)
    return {"status": status, "reason": reason, "worker_pid": os.getpid(), **flat, **guids}


def study_dir(study, out=None):
    """Default output folder of a study: ``results/studies/<name>``."""
    return Path(out) if out else Path("results") / "studies" / study.name


#: What the worker processes of a local cluster start with: imported once in the fork
#: server the workers are forked from (the run path of a task: numpy, fmpy, the master),
#: instead of in each worker after it starts.
WORKER_PRELOAD = ("distributed", "harness.studies.execute")


def _start_method():
    """The ``distributed.worker.multiprocessing-method`` of a local cluster: ``forkserver``
    where the platform has it (POSIX), with :data:`WORKER_PRELOAD` preloaded, else dask's
    default (``spawn``). A worker forked from the server starts in about half the time of
    a spawned one (a fresh interpreter importing dask and the harness), and nothing of
    this process (threads, loaded FMUs) is inherited: the server is a fresh interpreter."""
    import multiprocessing
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return {}
    import dask
    from distributed.utils import get_mp_context
    config = {"distributed.worker.multiprocessing-method": "forkserver"}
    with dask.config.set(config):
        # dask sets its own preload list once, on its first call: ours replaces it
        get_mp_context().set_forkserver_preload(list(WORKER_PRELOAD))
    # the server imports numpy for the workers: it starts with the environment dask gives a
    # worker before it starts (OPENBLAS_NUM_THREADS=1, ...), as a spawned worker would have it
    import multiprocessing.forkserver
    environ = {k: str(v) for k, v in dask.config.get("distributed.nanny.pre-spawn-environ").items()}
    saved = {k: os.environ.get(k) for k in environ}
    os.environ.update(environ)
    try:
        multiprocessing.forkserver.ensure_running()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return config


@contextlib.contextmanager
def connect(jobs=None, scheduler=None):
    """A dask ``Client``: to ``scheduler`` if given, else to a new LocalCluster of
    ``jobs`` single-threaded worker processes (no dashboard; started as
    :func:`_start_method` says). Closed on exit."""
    import dask
    from dask.distributed import Client, LocalCluster
    cluster = None
    with dask.config.set(_start_method() if scheduler is None else {}):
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


def _failed_row(key, exc):
    return {"status": "failed", "reason": f"{type(exc).__name__}: "
            + " ".join(str(exc).split())[:500]}


def run_tasks(task, items, client=None, progress=True, desc="runs", on_result=None,
              on_error=_failed_row, key_prefix=None):
    """The executor: ``task(*args)`` for each of ``items = [(key, args)]``, in this process
    (``client=None``) or on the dask cluster of ``client``.

    Calls ``on_result(key, result)`` as each finishes, in completion order, and returns
    ``{key: result}``. On a cluster, a task that raises (a ``KilledWorker`` after
    repeated worker deaths, ...) gives ``on_error(key, exception)`` as its result, or
    raises when ``on_error`` is None. ``key_prefix`` names the dask tasks
    ``<prefix>-<key>`` (unique keys); without it dask makes them.
    """
    from tqdm import tqdm
    out = {}
    bar = tqdm(total=len(items), desc=desc, unit="run", disable=not progress or not items,
               dynamic_ncols=True)

    def done(key, result):
        out[key] = result
        if on_result is not None:
            on_result(key, result)
        bar.update()

    try:
        if client is None:
            for key, args in items:
                done(key, task(*args))
            return out
        from dask.distributed import as_completed
        futures = {}
        for key, args in items:
            kw = {"key": f"{key_prefix}-{key}"} if key_prefix else {}
            f = client.submit(task, *args, pure=False, retries=0, **kw)
            futures[f.key] = (key, f)
        try:
            for fut in as_completed([f for _, f in futures.values()]):
                key = futures[fut.key][0]
                try:
                    result = fut.result()
                except Exception as e:  # KilledWorker after repeated worker deaths, ...
                    if on_error is None:
                        raise RunFailed(f"run {key} failed: {type(e).__name__}: {e}") from e
                    result = on_error(key, e)
                done(key, result)
                fut.release()
        finally:
            client.cancel([f for _, f in futures.values()])
    finally:
        bar.close()
    return out


def run_specs(items, fmu_dir, client=None, progress=True, desc="runs", on_result=None):
    """Run ``items = [(key, spec)]`` for the store's flat rows (``study``, ``tune``); calls
    ``on_result(key, row)`` as each finishes and returns ``{key: row}``. ``client=None``
    runs in this process. A task whose worker died too often is a ``failed`` row, not
    an exception."""
    fdir = str(Path(fmu_dir).resolve())
    return run_tasks(_task, [(key, (spec, fdir)) for key, spec in items], client, progress,
                     desc, on_result, key_prefix="run")


def run_many(specs, fmu_dir="build", jobs=None, csv_paths=None, keep_series=None,
             scheduler=None, progress=True, desc="runs"):
    """Run ``specs``; returns a list of ``(metrics, result or None)`` in their order.

    Parameters
    ----------
    specs : list of RunSpec
    fmu_dir : str or Path
        Folder with the three built FMUs.
    jobs : int, optional
        Worker processes of a local cluster (default: CPU count); 1 runs in-process.
    csv_paths : list of (path or None), optional
        Where to write each run's CSV.
    keep_series : list of bool, optional
        Which results to return with their time series.
    scheduler : str, optional
        Address of an existing dask scheduler (e.g. on a cluster).
    progress : bool
        Show a progress bar (tqdm).

    Raises
    ------
    RunFailed
        When a run's worker died repeatedly (a run that diverges is a result).

    Example: a gain sweep through FMI parameters::

        specs = [RunSpec(case=2, controller={"Proposed_k1_u": k}) for k in (2, 5, 10, 20)]
        for m, _ in run_many(specs, "build", jobs=2):
            print(m["controller"], m["tracking"]["rmse"])
    """
    n = len(specs)
    csv_paths = csv_paths or [None] * n
    keep_series = keep_series or [False] * n
    fdir = str(Path(fmu_dir).resolve())
    items = [(i, (s, fdir, c, k)) for i, (s, c, k) in enumerate(zip(specs, csv_paths, keep_series))]
    jobs = jobs or os.cpu_count() or 1
    if scheduler is None and (jobs == 1 or n <= 1):
        done = run_tasks(simulate, items, None, progress, desc, on_error=None)
    else:
        with connect(min(jobs, n), scheduler) as client:
            done = run_tasks(simulate, items, client, progress, desc, on_error=None)
    return [done[i] for i in range(n)]


def _param_columns(values):
    return {f"p:{k}": v for k, v in values.items()}


def run_study(study, out=None, fmu_dir="build", jobs=None, scheduler=None, progress=True,
              client=None, batch=32, interval=2.0):
    """Run every run of ``study`` not yet in the store ``<out>/store`` for these FMUs:
    runs stored by another FMU build (other GUIDs) and ``failed`` runs are run again,
    with one line on stderr saying how many.

    Parameters
    ----------
    study : harness.studies.study.Study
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
        parts = compact(store_path)     # one part per batch would grow without bound
    wall = time.perf_counter() - t0
    ran = sum(counts.values())
    return {"planned": len(runs), "skipped": len(runs) - len(todo), "ran": ran,
            "recomputed_other_build": len(rebuilt), "retried_failed": len(failed),
            "wall_time_s": wall, "runs_per_s": ran / wall if wall > 0 and ran else 0.0,
            "store": str(store_path), "parts": parts, "status": counts}
