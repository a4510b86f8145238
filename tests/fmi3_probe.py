"""Probes of an FMI 3.0 FMU's C layer through raw ctypes calls (no fmpy wrapper, so
every status is seen as returned), in a fresh process: ``python fmi3_probe.py <fmu>``
prints one JSON object of findings on stdout (tests/test_fmi3.py checks them).

Every call's status and every log line are recorded; the FMU must never return
fmi3Fatal (4) and must log a line with every fmi3Error.
"""
import ctypes as C
import json
import math
import os
import sys
import tempfile

from fmpy import extract, read_model_description

OK, WARNING, DISCARD, ERROR, FATAL = range(5)

LOG = C.CFUNCTYPE(None, C.c_void_p, C.c_int, C.c_char_p, C.c_char_p)
VR = C.c_uint32


def main(path):
    md = read_model_description(path)
    folder = extract(path, tempfile.mkdtemp(prefix="fmi3_probe_"))
    ident = md.coSimulation.modelIdentifier
    lib = C.CDLL(os.path.join(folder, "binaries", "x86_64-linux", ident + ".so"))
    res = os.path.join(folder, "resources") + os.sep
    token = md.instantiationToken.encode()
    log = []

    @LOG
    def logger(env, status, category, message):
        log.append((status, (category or b"").decode(), (message or b"").decode(errors="replace")))

    f = {}
    for name, res_t, args in [
        ("fmi3InstantiateCoSimulation", C.c_void_p,
         [C.c_char_p, C.c_char_p, C.c_char_p, C.c_bool, C.c_bool, C.c_bool, C.c_bool,
          C.c_void_p, C.c_size_t, C.c_void_p, LOG, C.c_void_p]),
        ("fmi3InstantiateModelExchange", C.c_void_p,
         [C.c_char_p, C.c_char_p, C.c_char_p, C.c_bool, C.c_bool, C.c_void_p, LOG]),
        ("fmi3InstantiateScheduledExecution", C.c_void_p,
         [C.c_char_p, C.c_char_p, C.c_char_p, C.c_bool, C.c_bool, C.c_void_p, LOG, C.c_void_p,
          C.c_void_p, C.c_void_p]),
        ("fmi3FreeInstance", None, [C.c_void_p]),
        ("fmi3EnterInitializationMode", C.c_int,
         [C.c_void_p, C.c_bool, C.c_double, C.c_double, C.c_bool, C.c_double]),
        ("fmi3ExitInitializationMode", C.c_int, [C.c_void_p]),
        ("fmi3EnterEventMode", C.c_int, [C.c_void_p]),
        ("fmi3EnterStepMode", C.c_int, [C.c_void_p]),
        ("fmi3Terminate", C.c_int, [C.c_void_p]),
        ("fmi3Reset", C.c_int, [C.c_void_p]),
        ("fmi3GetFloat64", C.c_int, [C.c_void_p, C.POINTER(VR), C.c_size_t,
                                     C.POINTER(C.c_double), C.c_size_t]),
        ("fmi3SetFloat64", C.c_int, [C.c_void_p, C.POINTER(VR), C.c_size_t,
                                     C.POINTER(C.c_double), C.c_size_t]),
        ("fmi3GetInt32", C.c_int, [C.c_void_p, C.POINTER(VR), C.c_size_t,
                                   C.POINTER(C.c_int32), C.c_size_t]),
        ("fmi3SetInt32", C.c_int, [C.c_void_p, C.POINTER(VR), C.c_size_t,
                                   C.POINTER(C.c_int32), C.c_size_t]),
        ("fmi3GetFloat32", C.c_int, [C.c_void_p, C.POINTER(VR), C.c_size_t,
                                     C.POINTER(C.c_float), C.c_size_t]),
        ("fmi3DoStep", C.c_int, [C.c_void_p, C.c_double, C.c_double, C.c_bool,
                                 C.POINTER(C.c_bool), C.POINTER(C.c_bool), C.POINTER(C.c_bool),
                                 C.POINTER(C.c_double)]),
        ("fmi3GetFMUState", C.c_int, [C.c_void_p, C.POINTER(C.c_void_p)]),
        ("fmi3SetFMUState", C.c_int, [C.c_void_p, C.c_void_p]),
        ("fmi3FreeFMUState", C.c_int, [C.c_void_p, C.POINTER(C.c_void_p)]),
        ("fmi3SerializedFMUStateSize", C.c_int, [C.c_void_p, C.c_void_p, C.POINTER(C.c_size_t)]),
        ("fmi3SerializeFMUState", C.c_int, [C.c_void_p, C.c_void_p, C.c_void_p, C.c_size_t]),
        ("fmi3DeserializeFMUState", C.c_int, [C.c_void_p, C.c_void_p, C.c_size_t,
                                              C.POINTER(C.c_void_p)]),
    ]:
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = res_t, args
        f[name[4:]] = fn

    statuses = []
    out = {}

    def call(label, name, *args):
        n = len(log)
        st = f[name](*args)
        statuses.append(st)
        out[label] = {"status": st, "logged": [m for _, _, m in log[n:]]}
        return st

    def inst(name=b"probe", token=token, event_mode=False):
        return f["InstantiateCoSimulation"](name, token, res.encode(), False, True, event_mode,
                                            False, None, 0, None, logger, None)

    # instantiation: only co-simulation, the right token, no event mode
    n = len(log)
    out["model_exchange"] = {"null": not f["InstantiateModelExchange"](
        b"me", token, res.encode(), False, True, None, logger), "logged": [m for _, _, m in log[n:]]}
    n = len(log)
    out["scheduled"] = {"null": not f["InstantiateScheduledExecution"](
        b"se", token, res.encode(), False, True, None, logger, None, None, None),
        "logged": [m for _, _, m in log[n:]]}
    n = len(log)
    out["wrong_token"] = {"null": not inst(token=b"{00000000-0000-0000-0000-000000000000}"),
                          "logged": [m for _, _, m in log[n:]]}
    n = len(log)
    out["event_mode"] = {"null": not inst(event_mode=True), "logged": [m for _, _, m in log[n:]]}
    n = len(log)
    out["null_token"] = {"null": not inst(token=None), "logged": [m for _, _, m in log[n:]]}

    c = inst()
    assert c, log
    variables = {v.name: v for v in md.modelVariables}
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    fixed = [v for v in md.modelVariables if v.causality == "parameter" and v.variability == "fixed"
             and v.type == "Float64"]
    t_vr = variables["time"].valueReference

    def vrs(*v):
        return (VR * len(v))(*v)

    def dbl(*x):
        return (C.c_double * len(x))(*x)

    flags = [C.c_bool(True) for _ in range(3)]
    last = C.c_double(-1.0)

    def step(label, t, h):
        for b in flags:
            b.value = True
        last.value = -1.0
        st = call(label, "DoStep", c, t, h, True, *(C.byref(b) for b in flags), C.byref(last))
        out[label].update(flags=[b.value for b in flags], last=last.value)
        return st

    def outs():
        y = (C.c_double * len(outputs))()
        f["GetFloat64"](c, vrs(*[v.valueReference for v in outputs]), len(outputs), y, len(outputs))
        return list(y)

    step("step_before_init", 0.0, 0.01)
    call("get_in_instantiated", "GetFloat64", c, vrs(outputs[0].valueReference), 1, dbl(0.0), 1)
    call("enter_init", "EnterInitializationMode", c, False, 0.0, 0.0, False, 0.0)
    if md.modelName == "NavigationSensors":   # noise, so that the outputs move (inputs stay 0)
        call("set_noise", "SetFloat64", c, vrs(variables["sigma_position"].valueReference), 1,
             dbl(0.5), 1)
    call("exit_init", "ExitInitializationMode", c)
    t = dbl(-1.0)
    call("get_time", "GetFloat64", c, vrs(t_vr), 1, t, 1)
    out["get_time"]["value"] = t[0]
    call("set_output", "SetFloat64", c, vrs(outputs[0].valueReference), 1, dbl(1.0), 1)
    call("set_time", "SetFloat64", c, vrs(t_vr), 1, dbl(1.0), 1)
    call("bad_vr", "GetFloat64", c, vrs(t_vr + 1), 1, dbl(0.0), 1)
    call("n_values", "GetFloat64", c, vrs(outputs[0].valueReference), 1, dbl(0.0, 0.0), 2)
    call("int_of_float", "GetInt32", c, vrs(outputs[0].valueReference), 1, (C.c_int32 * 1)(), 1)
    if fixed:
        call("set_fixed_after_init", "SetFloat64", c, vrs(fixed[0].valueReference), 1,
             dbl(1.0), 1)
    call("float32_one", "GetFloat32", c, vrs(0), 1, (C.c_float * 1)(), 1)
    call("float32_none", "GetFloat32", c, vrs(), 0, (C.c_float * 1)(), 0)
    call("event_mode_call", "EnterEventMode", c)
    call("step_mode_call", "EnterStepMode", c)
    h = 0.01
    for k in range(30):
        st = step("step", k * h, h)
        assert st == OK, log[-3:]
    out["time_after_steps"] = out["step"]["last"]
    # each output argument of fmi3DoStep NULL in turn: fmi3Error, a log line, time unchanged
    for i, name in enumerate(("eventHandlingNeeded", "terminateSimulation", "earlyReturn",
                              "lastSuccessfulTime")):
        args = [C.byref(b) for b in flags] + [C.byref(last)]
        args[i] = None
        call(f"null_{name}", "DoStep", c, 30 * h, h, True, *args)
    step("wrong_point", 0.0, h)
    step("bad_step", 30 * h, -h)
    # FMU state: save at t = 0.3, 20 more steps, restore, the same 20 steps again
    s = C.c_void_p()
    call("get_state", "GetFMUState", c, C.byref(s))
    first = []
    for k in range(30, 50):
        step("step", k * h, h)
        first.append(outs())
    call("set_state", "SetFMUState", c, s)
    call("get_time_restored", "GetFloat64", c, vrs(t_vr), 1, t, 1)
    out["get_time_restored"]["value"] = t[0]
    again = []
    for k in range(30, 50):
        step("step", k * h, h)
        again.append(outs())
    out["state_replay_equal"] = first == again
    out["outputs_move"] = first[0] != first[-1]
    size = C.c_size_t()
    call("state_size", "SerializedFMUStateSize", c, s, C.byref(size))
    buf = (C.c_char * size.value)()
    call("serialize", "SerializeFMUState", c, s, buf, size.value)
    s2 = C.c_void_p()
    call("deserialize", "DeserializeFMUState", c, buf, size.value, C.byref(s2))
    call("set_deserialized", "SetFMUState", c, s2)
    third = []
    for k in range(30, 50):
        step("step", k * h, h)
        third.append(outs())
    out["serialized_replay_equal"] = first == third
    bad = bytearray(bytes(buf))
    bad[20] ^= 0xFF                                  # inside the token
    bad_buf = (C.c_char * len(bad)).from_buffer(bad)
    s3 = C.c_void_p()
    call("deserialize_corrupt", "DeserializeFMUState", c, bad_buf, len(bad), C.byref(s3))
    # a step the model rejects: fmi3Discard, StepDiscarded, terminate allowed
    if inputs:
        call("set_nan", "SetFloat64", c, vrs(inputs[0].valueReference), 1, dbl(math.nan), 1)
        step("discard", 50 * h, h)
        step("step_after_discard", 50 * h, h)
        call("terminate_after_discard", "Terminate", c)
    else:
        call("terminate", "Terminate", c)
    call("step_after_terminate", "DoStep", c, 50 * h, h, True, *(C.byref(b) for b in flags),
         C.byref(last))
    call("reset", "Reset", c)
    call("enter_init_again", "EnterInitializationMode", c, False, 0.0, 0.0, False, 0.0)
    call("exit_init_again", "ExitInitializationMode", c)
    step("step_after_reset", 0.0, h)
    f["FreeFMUState"](c, C.byref(s))
    f["FreeFMUState"](c, C.byref(s2))
    f["FreeInstance"](c)
    out["fatal"] = FATAL in statuses
    out["errors_without_log"] = [k for k, v in out.items() if isinstance(v, dict)
                                 and v.get("status") == ERROR and not v.get("logged")]
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
