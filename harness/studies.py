"""Many runs at once: parameter studies on a laptop or a cluster.

:func:`run_many` runs a list of :class:`harness.master.RunSpec` and returns,
in order, their metrics (and optionally their time series). With ``jobs=1``
the runs go one after another in this process; otherwise they are spread over
a dask.distributed cluster (a local one with ``jobs`` worker processes, or
an existing one given by its scheduler address). Each worker process loads
the FMUs once and resets them between runs.

Example: a gain sweep through FMI parameters::

    specs = [RunSpec(case=2, controller={"Proposed_k1_u": k}) for k in (2, 5, 10, 20)]
    for m, _ in run_many(specs, "build", jobs=2):
        print(m["controller"], m["tracking"]["rmse"])
"""
import os
from pathlib import Path

from .master import CoSimulation
from .metrics import run_metrics

__all__ = ["run_many", "simulate"]

_SIMS = {}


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


def run_many(specs, fmu_dir="build", jobs=None, csv_paths=None, keep_series=None,
             scheduler=None, progress=True, desc="runs"):
    """Run ``specs``; returns a list of ``(metrics, result or None)`` in order.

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
    """
    n = len(specs)
    csv_paths = csv_paths or [None] * n
    keep_series = keep_series or [False] * n
    jobs = jobs or os.cpu_count() or 1
    from tqdm import tqdm
    bar = tqdm(total=n, desc=desc, unit="run", disable=not progress, dynamic_ncols=True)
    out = [None] * n
    if scheduler is None and (jobs == 1 or n == 1):
        for i, spec in enumerate(specs):
            out[i] = simulate(spec, fmu_dir, csv_paths[i], keep_series[i])
            bar.update()
        bar.close()
        return out
    from dask.distributed import Client, LocalCluster, as_completed
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=min(jobs, n), threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=40)
    client = Client(cluster if cluster is not None else scheduler)
    try:
        fdir = str(Path(fmu_dir).resolve())
        futures = [client.submit(simulate, s, fdir, c, k, pure=False)
                   for s, c, k in zip(specs, csv_paths, keep_series)]
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in as_completed(futures):
            out[index[fut.key]] = fut.result()
            bar.update()
    finally:
        bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
    return out
