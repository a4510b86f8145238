"""Worker of tests/test_hostile_states.py (a fresh interpreter): hostile serialised FMU
states set on a thread with a small stack.

    python hostile_state_worker.py FMU FMI STACK_KB

Makes a valid serialised state, then two hostile ones of consistent sizes: the Python part
replaced by 100 000 nested JSON arrays, and the header's time set to NaN (bytes 104-111).
Deserialises and sets each on a thread whose stack is STACK_KB KiB, then steps once more
from the valid state. fmpy prints the FMU's log lines; the last line is JSON with the
statuses.
"""
import ctypes
import json
import math
import struct
import sys
import threading

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

HEADER = 136                    # sizeof(BlobHeader), state_blob.h
TIME_AT, PY_SIZE_AT = 104, 128


def main(fmu, fmi, stack_kb):
    fmi = int(fmi)
    d = extract(fmu)
    md = read_model_description(d)
    cls = FMU2Slave if fmi == 2 else FMU3Slave
    s = cls(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="hostile")
    s.instantiate(loggingOn=True)            # fmpy prints the FMU's log lines on stdout
    if fmi == 2:
        s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 0.01)
    st = s.getFMUstate() if fmi == 2 else s.getFMUState()
    good = bytes(s.serializeFMUstate(st) if fmi == 2 else s.serializeFMUState(st))
    n_vals = struct.unpack_from("<Q", good, 80)[0]
    head = bytearray(good[:HEADER + 8 * n_vals])
    deep = ("[" * 100_000 + "]" * 100_000).encode()
    struct.pack_into("<Q", head, PY_SIZE_AT, len(deep))
    hostile = {"deep": bytes(head) + deep}
    nan_time = bytearray(good)
    nan_time[TIME_AT:TIME_AT + 8] = b"\xff" * 8
    hostile["nan_time"] = bytes(nan_time)
    lib = s.dll
    out = {}

    def attempt(name, blob):
        buf = (ctypes.create_string_buffer(blob, len(blob)) if fmi == 2
               else (ctypes.c_uint8 * len(blob)).from_buffer_copy(blob))
        state = ctypes.c_void_p()
        fn = lib.fmi2DeSerializeFMUstate if fmi == 2 else lib.fmi3DeserializeFMUState
        setf = lib.fmi2SetFMUstate if fmi == 2 else lib.fmi3SetFMUState
        a = fn(s.component, buf, ctypes.c_size_t(len(blob)), ctypes.byref(state))
        b = setf(s.component, state) if a == 0 else None
        out[name] = {"deserialize": a, "set": b}

    for name, blob in hostile.items():
        threading.stack_size(int(stack_kb) * 1024)
        t = threading.Thread(target=attempt, args=(name, blob))
        t.start()
        t.join()
    threading.stack_size(0)
    # the instance still works: set the valid state and step on from it
    attempt("good", good)
    out["step_after"] = int(lib.fmi2DoStep(s.component, 0.01, 0.01, 1) if fmi == 2 else
                            lib.fmi3DoStep(s.component, 0.01, 0.01, 1, *(ctypes.byref(ctypes.c_bool())
                                                                         for _ in range(3)),
                                           ctypes.byref(ctypes.c_double())))
    print(json.dumps(out))


if __name__ == "__main__":
    main(*sys.argv[1:])
