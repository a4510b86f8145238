"""Interface records of the project's FMUs (SPEC section 6).

An FMU's interface is three tables of :data:`Variable` (inputs, outputs,
parameters); value references are the positions in that order. The slave,
the build (``fmubuild``: modelDescription.xml, documentation) and the harness read
the same tables.
"""
from collections import namedtuple
from dataclasses import field, make_dataclass

__all__ = ["Variable", "params_class", "choices_text", "selector"]

#: One interface variable.
#:
#: ``kind`` is ``"real"``, ``"integer"`` or ``"string"`` (a parameter only: FMI
#: String, held by the slave, not in the value buffer); ``variability`` applies to
#: parameters (``"fixed"`` or ``"tunable"``); ``min``/``max`` bound a
#: parameter (checked by the model at initialisation, written to the XML);
#: ``choices`` names the values of a selector, ``((value, name, meaning), ...)``.
#: Selectors are FMI Integer variables, never Enumerations: libcosim (OSP) and
#: ecos drop Enumeration variables (SPEC section 6).
Variable = namedtuple("Variable", "name start unit description variability kind min max choices",
                      defaults=(None, "", "", "continuous", "real", None, None, None))


def choices_text(v):
    """``"1 = BSMC (...), 2 = ..."`` for a selector, '' otherwise."""
    if not v.choices:
        return ""
    return ", ".join(f"{value} = {name} ({meaning})" for value, name, meaning in v.choices)


def selector(name, start, what, choices, variability="fixed"):
    """A selector: an FMI Integer parameter whose bounds and the value list of its
    description come from ``choices`` (``((value, name, meaning), ...)``), so they
    cannot disagree."""
    values = [value for value, _, _ in choices]
    return Variable(name, start, "", f"{what}: " + ", ".join(f"{value} = {item}" for value, item, _
                                                             in choices),
                    variability, "integer", min(values), max(values), choices)


def params_class(name, parameters, doc="", namespace=None):
    """A dataclass with one field per parameter of a :data:`Variable` table,
    defaulted to its start value."""
    kinds = {"real": float, "integer": int, "string": str}
    return make_dataclass(name, [(v.name, kinds[v.kind],
                                  field(default=v.start)) for v in parameters],
                          namespace={"__doc__": doc or f"Parameters of {name}.",
                                     **(namespace or {})})
