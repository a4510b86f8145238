"""Python side of the project's FMI layer (``fmu_src/runtime/``: FMI 2.0 and 3.0), shared by
every FMU.

:mod:`fmislave.variables` holds the :data:`Variable` record that every FMU's
interface table is written in; :mod:`fmislave.slave` is the run-time protocol
the C layer drives (:class:`fmislave.slave.TableSlave`). Standard library
only: this package runs inside the FMUs.
"""
__all__ = ["Variable", "params_class", "choices_text", "ModelError", "StepRejected",
           "CannotContinue", "TableSlave", "Model"]

from .variables import Variable, choices_text, params_class
from .slave import CannotContinue, Model, ModelError, StepRejected, TableSlave
