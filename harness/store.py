"""A Parquet store of per-run metrics, keyed by the deterministic run id.

The store is a folder of Parquet part files (``part-*.parquet``), one per
flushed batch, each written to a temporary name and renamed into place, so an
interrupted study never leaves a half-written part behind. Reading concatenates
the parts (:func:`read_store`); a study skips the run ids already there
(:func:`finished_ids`). The client is the only writer, and it writes each id of
a study at most once.

Columns: ``run_id``, ``study``, ``status`` (``ok``, ``lost``, ``diverged`` or
``failed``), ``reason``, ``case``, ``method``, ``preset``, ``h``, ``T``,
``sample``, ``spec`` (the canonical run spec, JSON), ``values`` (the varied
values, JSON), one column ``p:<name>`` per varied parameter, and the metrics of
SPEC section 7 flattened (see :func:`flat_metrics`).
"""
import json
import os
import time
import uuid
from pathlib import Path

from .metrics import LOST_MAE, classify

__all__ = ["Store", "read_store", "finished_ids", "flat_metrics", "classify", "LOST_MAE"]


def flat_metrics(m):
    """One flat ``{column: number}`` dict of a :func:`harness.metrics.run_metrics` result.

    Tracking ``rmse``, ``mae`` (of abs(e)) and per axis, ``final_mae_20s`` (the MAE over
    the final window of ``final_window_s`` seconds, :func:`harness.metrics.final_window`),
    ``max_error`` [m], ``t_first_1m``, ``t_reached``, ``wall_time_s`` [s];
    control ``max_abs_X/M/N``, ``tv_X/M/N``, ``energy_X/M/N`` [N, N.m];
    estimation RMSE ``est_rmse_u/q/r`` where the method has an observer.
    """
    out = {"t_reached": m.get("t_reached"), "wall_time_s": m.get("wall_time_s")}
    for k, v in m.get("tracking", {}).items():
        out[k] = v
    for k, v in m.get("control", {}).items():
        if not isinstance(v, list):
            out[k] = v
    est = m.get("estimation")
    if est:
        for c in "uqr":
            out[f"est_rmse_{c}"] = est[f"rmse_{c}"]
    return {k: (None if v is None else float(v)) for k, v in out.items()}


def _parts(path):
    return sorted(Path(path).glob("part-*.parquet"))


def read_store(path, columns=None):
    """All rows of the store at ``path`` as a ``pyarrow.Table`` (None if there are none)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    tables = [pq.read_table(p) for p in _parts(path)]
    if not tables:
        return None
    table = pa.concat_tables(tables, promote_options="permissive")
    if columns is not None:
        table = table.select([c for c in columns if c in table.column_names])
    return table


def finished_ids(path):
    """Run ids already in the store at ``path`` (a set)."""
    import pyarrow.parquet as pq
    ids = set()
    for p in _parts(path):
        ids.update(pq.read_table(p, columns=["run_id"]).column("run_id").to_pylist())
    return ids


class Store:
    """Appends rows to the store at ``path`` in batches.

    Parameters
    ----------
    path : str or Path
        The store folder (created).
    batch : int
        Rows per part file.
    interval : float
        Seconds after which a non-empty batch is written anyway.
    """

    def __init__(self, path, batch=64, interval=5.0):
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        self.batch, self.interval = batch, interval
        self._rows, self._last = [], time.monotonic()
        self.written = 0

    def add(self, row):
        self._rows.append(row)
        if len(self._rows) >= self.batch or time.monotonic() - self._last > self.interval:
            self.flush()

    def flush(self):
        """Write the pending rows as one part file (atomically)."""
        import pyarrow as pa
        import pyarrow.parquet as pq
        self._last = time.monotonic()
        if not self._rows:
            return
        names = []
        for r in self._rows:
            for k in r:
                if k not in names:
                    names.append(k)
        cols = {}
        for k in names:
            vals = [r.get(k) for r in self._rows]
            if all(v is None or isinstance(v, (int, float)) and not isinstance(v, bool)
                   for v in vals) and k not in ("case", "sample"):
                cols[k] = pa.array([None if v is None else float(v) for v in vals], pa.float64())
            elif k in ("case", "sample"):
                cols[k] = pa.array(vals, pa.int64())
            else:
                cols[k] = pa.array([None if v is None else str(v) for v in vals], pa.string())
        table = pa.table(cols)
        name = f"part-{time.strftime('%Y%m%dT%H%M%S')}-{uuid.uuid4().hex[:8]}.parquet"
        tmp = self.path / f".{name}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, self.path / name)
        self.written += len(self._rows)
        self._rows = []

    def close(self):
        self.flush()


def row_json(d):
    return json.dumps(d, sort_keys=True)
