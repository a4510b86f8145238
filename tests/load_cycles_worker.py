"""Worker of tests/test_load_cycles.py (run in a fresh interpreter): instantiate, initialise,
step, free an FMU ``n`` times through fmpy and print the growth per cycle after warm-up.

    python load_cycles_worker.py FMU FMI {unload,keep} WARMUP CYCLES [STATES]

``unload``: every cycle loads the binary and ``freeInstance()`` unloads it (fmpy's
``simulate_fmu`` in a loop); ``keep``: one loaded binary, instances freed with the raw
free function. ``STATES`` (default 0): FMU states got in each cycle and never freed by
the host (FreeInstance must free them). Prints one JSON line: the least-squares slopes per cycle of the C heap
in use (``mallinfo2``: ``uordblks + hblkhd`` [B]) and of CPython's allocated blocks
(``sys.getallocatedblocks``), and the RSS [B].
"""
import ctypes
import gc
import json
import sys

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave


class MallInfo2(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd",
                                               "usmblks", "fsmblks", "uordblks", "fordblks",
                                               "keepcost")]


def main(fmu, fmi, mode, warmup, cycles, states=0):
    libc = ctypes.CDLL("libc.so.6")
    libc.mallinfo2.restype = MallInfo2
    d = extract(fmu)
    md = read_model_description(d)
    fmi = int(fmi)
    cls = FMU2Slave if fmi == 2 else FMU3Slave     # fmpy passes `guid` as FMI 3.0's token
    slave = None

    def cycle():
        nonlocal slave
        if slave is None or mode == "unload":
            slave = cls(unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName="cycle", guid=md.guid)
        slave.instantiate()
        if fmi == 2:
            slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slave.doStep(0.0, 0.01)
        for _ in range(int(states)):           # left to fmi2FreeInstance / fmi3FreeInstance
            slave.getFMUstate() if fmi == 2 else slave.getFMUState()
        slave.terminate()
        if mode == "unload":
            slave.freeInstance()
        elif fmi == 2:
            slave.fmi2FreeInstance(slave.component)
        else:
            slave.fmi3FreeInstance(slave.component)

    def sample():
        gc.collect()
        m = libc.mallinfo2()
        with open("/proc/self/statm") as f:
            rss = int(f.read().split()[1]) * 4096
        return m.uordblks + m.hblkhd, sys.getallocatedblocks(), rss

    for _ in range(int(warmup)):
        cycle()
    xs = []
    for _ in range(int(cycles)):
        cycle()
        xs.append(sample())

    def slope(ys):
        n = len(ys)
        mx, my = (n - 1) / 2, sum(ys) / n
        return (sum((i - mx) * (y - my) for i, y in enumerate(ys))
                / sum((i - mx) ** 2 for i in range(n)))

    heap, blocks, rss = zip(*xs)
    print(json.dumps({"heap_per_cycle": slope(heap), "blocks_per_cycle": slope(blocks),
                      "rss_per_cycle": slope(rss), "cycles": len(xs)}))


if __name__ == "__main__":
    main(*sys.argv[1:])
