"""A study at scale through a real dask cluster: a `dask scheduler` and `dask worker`
processes on this machine (loopback), the study file studies/scale_10k.toml (10 000
runs of 1 s), then a rerun that skips everything.

    python benchmarks/scale_study.py [--workers 2] [--study studies/scale_10k.toml] [--out DIR]

Prints runs per second, the peak resident memory of the client and of each worker,
the store's size and number of files, and the time of the rerun. A benchmark, not a
test: it prints its figures and never fails on them.
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _peak_rss_mb():
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _wait_for(address, timeout=60):
    from distributed import Client
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        try:
            return Client(address, timeout=5)
        except OSError:
            time.sleep(0.5)
    raise RuntimeError(f"no scheduler at {address} after {timeout} s")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--study", default=str(ROOT / "studies" / "scale_10k.toml"))
    ap.add_argument("--fmus", default=str(ROOT / "build"))
    ap.add_argument("--out", default=None, help="study folder (default: a temporary one)")
    ap.add_argument("--port", type=int, default=8786)
    args = ap.parse_args(argv)
    from harness.studies.execute import run_study
    from harness.studies.study import load_study
    study = load_study(args.study, args.fmus)
    out = Path(args.out or tempfile.mkdtemp(prefix="scale_study_"))
    dask = shutil.which("dask") or str(Path(sys.executable).with_name("dask"))
    address = f"tcp://127.0.0.1:{args.port}"
    out.mkdir(parents=True, exist_ok=True)
    logs = open(out.parent / f"{out.name}_dask.log", "w")
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(args.port),
                               "--no-dashboard"], stdout=logs, stderr=subprocess.STDOUT)]
    try:
        client = _wait_for(address)
        for _ in range(args.workers):
            procs.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1",
                                           "--nworkers", "1", "--no-dashboard",
                                           "--memory-limit", "0"], stdout=logs,
                                          stderr=subprocess.STDOUT, cwd=ROOT))
        client.wait_for_workers(args.workers, timeout=120)
        print(f"{study.name}: {address}, {args.workers} dask worker processes, load average "
              f"{os.getloadavg()[0]:.1f}")
        first = run_study(study, out, args.fmus, client=client, progress=False)
        workers = client.run(_peak_rss_mb)
        t0 = time.perf_counter()
        second = run_study(study, out, args.fmus, client=client, progress=False)
        rerun = time.perf_counter() - t0
        client.close()
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
        logs.close()
    store = Path(first["store"])
    files = [p for p in store.iterdir() if p.is_file()]
    size = sum(p.stat().st_size for p in files)
    print(f"  first run: {first['ran']} runs in {first['wall_time_s']:.1f} s = "
          f"{first['runs_per_s']:.1f} runs/s; outcomes {first['status']}")
    print(f"  peak resident memory: client {_peak_rss_mb():.0f} MB; workers "
          + ", ".join(f"{v:.0f} MB" for v in workers.values()))
    print(f"  store: {len(files)} file(s), {size / 2**20:.2f} MB ({store})")
    print(f"  rerun: {second['skipped']} of {second['planned']} skipped, {second['ran']} run, "
          f"{rerun:.2f} s (planning and reading the store included)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
