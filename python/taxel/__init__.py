"""taxel: compile, run and train tactile graph neural networks on a CPU.

Spiking graph networks (TactileSGNet, SGCN) run on event-based taxel data, [taxels, 2, T] spike
trains; static graph networks (HGCN, GCN, FNN) run on one tactile frame of a hand with its joint
angles. A model file (.pbtxt, weights in .safetensors) compiles into a plan; a plan runs in
batches (Plan.run) or one time bin at a time (Plan.stream).

    import taxel
    plan = taxel.compile("models/sgcn_objects.pbtxt")      # or taxel.load("sgcn.plan")
    result = plan.run(x)                                   # x: float32 [B, 39, 2, T]
    result.scores, result.predictions

Errors in files raise taxel.Error (a RuntimeError); bad arrays raise ValueError. Both carry the
message taxel's command-line tool prints.
"""

from taxel._taxel import (  # noqa: F401
    Error,
    Plan,
    Result,
    Stream,
    __version__,
    compile,
    inspect,
    load,
    sweep,
    sweep_collect,
    sweep_status,
    train,
)
from taxel._safetensors import export_state_dict  # noqa: F401

__all__ = [
    "Error",
    "Plan",
    "Result",
    "Stream",
    "__version__",
    "compile",
    "export_state_dict",
    "inspect",
    "load",
    "sweep",
    "sweep_collect",
    "sweep_status",
    "train",
]
