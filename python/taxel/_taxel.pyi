# Type stubs for taxel's compiled module (python/plan_bindings.cc, python/tools_bindings.cc).
from typing import Any, Callable, Dict, List, Optional

import numpy as np
import numpy.typing as npt

__version__: str

class Error(RuntimeError):
    """A file taxel refused (model, plan, weights, data), with taxel's message."""

class Result:
    @property
    def scores(self) -> npt.NDArray[np.float32]:
        """float32 [batch, outputs]: spike rates or votes (spiking), sigmoid scores (static)."""
    @property
    def predictions(self) -> npt.NDArray[Any]:
        """Spiking: uint32 [batch] argmax classes. Static: uint8 [batch, outputs], 1 where score > 0.5."""
    @property
    def trace(self) -> List[Dict[str, Any]]:
        """Per plan step (run(..., trace=True)): name, width, is_lif, first_output, spike_counts, first_membrane."""

class Stream:
    def push(self, bin: npt.NDArray[np.float32]) -> None:
        """Feeds one time bin, float32 [taxels, channels]; raises ValueError on a bad bin."""
    @property
    def scores(self) -> npt.NDArray[np.float32]: ...
    @property
    def predicted_class(self) -> int: ...
    @property
    def bins_seen(self) -> int: ...
    def reset(self) -> None: ...

class Plan:
    def run(self, *inputs: npt.NDArray[np.float32], threads: int = 1, trace: bool = False) -> Result:
        """Runs a batch: spiking plans take [batch, taxels, channels, T]; static plans one array per input."""
    def stream(self) -> Stream:
        """A new Stream over this (spiking) plan."""
    @property
    def name(self) -> str: ...
    @property
    def producer(self) -> str: ...
    @property
    def version(self) -> int: ...
    @property
    def is_static(self) -> bool: ...
    @property
    def inputs(self) -> List[Dict[str, Any]]: ...
    @property
    def num_outputs(self) -> int: ...

def load(plan_path: str) -> Plan:
    """Reads and checks a plan file."""

def compile(
    model_path: str,
    *,
    weights: Optional[str] = None,
    output: Optional[str] = None,
    fold_batch_norm: bool = True,
    fuse_pool_into_conv: bool = True,
    conv_order: str = "auto",
    propagation: str = "auto",
    theta: str = "auto",
    fuse_epilogue: bool = True,
) -> Plan:
    """Validates and compiles a model file, as `taxel compile` does."""

def inspect(path: str) -> Dict[str, Any]:
    """What `taxel inspect --json` prints for a model or plan file."""

def train(
    model: str,
    *,
    data: str,
    out: Optional[str] = None,
    epochs: int = 100,
    seed: int = 0,
    batch_size: Optional[int] = None,
    lr: float = 1e-3,
    lr_step: int = 40,
    lr_factor: float = 0.1,
    shuffle: bool = False,
    threads: int = 1,
    init_from_model: bool = False,
    restart: bool = False,
    loss: str = "bce",
    verbose: bool = False,
    on_epoch: Optional[Callable[[Dict[str, Any]], None]] = None,
    validation: Optional[str] = None,
    validation_seed: int = 0,
    lr_schedule: str = "step",
    weight_decay: float = 0.0,
    surrogate_half_width: float = 0.5,
    augment_shift: int = 0,
    augment_jitter: int = 0,
    augment_taxel_dropout: float = 0.0,
    augment_polarity_flip: float = 0.0,
    augment_mirror: str = "none",
    learn_lif: bool = False,
) -> Dict[str, Any]:
    """Trains a model file's architecture as `taxel train` does; returns the run's summary."""

def sweep(
    model: str,
    *,
    data: str,
    out: str = "runs/sweep",
    configs: List[str] = ...,
    tdbn: List[str] = ...,
    seeds: int = 5,
    jobs: int = 2,
    train_options: Dict[str, Any] = ...,
    backend: str = "local",
    executable: Optional[str] = None,
    partition: str = "",
    time: str = "",
    cpus_per_task: int = 0,
    throttle: int = 0,
    sbatch_flags: List[str] = ...,
    dry_run: bool = False,
) -> Dict[str, Any]:
    """`taxel sweep`, here (backend='local') or as a Slurm job array (backend='slurm')."""

def sweep_status(out: str) -> List[Dict[str, Any]]:
    """`taxel sweep status`: each run's state, epochs done and Slurm's state."""

def sweep_collect(out: str) -> str:
    """`taxel sweep collect`: the tables of the finished runs (also written to out/summary.md)."""
