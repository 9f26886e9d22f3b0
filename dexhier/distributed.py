"""Data-parallel training on ``torch.distributed``, one process per device, as torchrun starts it.

torchrun sets ``WORLD_SIZE``, ``RANK`` and ``LOCAL_RANK``; :func:`init` reads them, joins the
process group (NCCL for CUDA, gloo for the CPU) and gives the rank its device
(``cuda:LOCAL_RANK``). Without torchrun nothing is initialised, :func:`world_size` is 1 and every
helper here leaves its input as it is, so a single process trains exactly as it would without
this module.

The helpers are what the learners and the loop reduce across ranks: sums of tensors
(:func:`all_reduce_sum_`), moments of data spread over the ranks (:func:`pooled_mean_var`),
gradients (:class:`AveragedGradients`, one all-reduce of one flat buffer), logged metrics
(:func:`mean_over_ranks`), rank 0's decisions (:func:`rank0_decides`), and checks that every
rank holds rank 0's tensors (:func:`broadcast_tensors_`, :func:`check_same`).

Faults. Every collective waits at most the ``timeout_minutes`` given to :func:`init`. A rank that
dies (an exception, a kill) ends with a non-zero status, and torchrun's agent then stops the
other ranks; a rank that hangs makes the others' next collective fail once the timeout has
passed (NCCL: its watchdog aborts the communicator and ends the process; gloo: the collective
raises). Either way the job stops, with the failing rank's error in torchrun's report, rather
than waiting forever. One exception: the all-reduces inside a captured CUDA graph
(``ppo.cuda_graph``) are replayed outside NCCL's watchdog, so a rank that hangs (rather than
dies) leaves the others waiting in the replay; ``ppo.cuda_graph=false`` keeps every collective
under the timeout.
"""

from __future__ import annotations

import contextlib
import datetime
import importlib
import math
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence

import numpy as np
import torch
import torch.distributed as dist

LAUNCH_VARIABLES = ("WORLD_SIZE", "RANK", "LOCAL_RANK")
STRICT_METRICS = ("loss", "grad_norm")
"""Prefixes of the metrics that :func:`mean_over_ranks` makes NaN when any rank's is not finite
(a diverged update must show on every rank, so that every rank stops)."""
COUNT_METRICS = ("episodes", "info/sim_faults")
"""Metrics that count (finished episodes, sim faults): summed over the ranks."""

_host_group: dist.ProcessGroup | None = None  # gloo, beside an NCCL group: host-side decisions


def launched() -> bool:
    """Whether this process was started by torchrun (``WORLD_SIZE`` is set)."""
    return "WORLD_SIZE" in os.environ


def initialised() -> bool:
    return dist.is_available() and dist.is_initialized()


def world_size() -> int:
    """Ranks in the job (1 without torchrun)."""
    return dist.get_world_size() if initialised() else 1


def rank() -> int:
    """This process's rank (0 without torchrun)."""
    return dist.get_rank() if initialised() else 0


def is_main() -> bool:
    """Rank 0: the one that logs and writes checkpoints."""
    return rank() == 0


def init(device: str, *, timeout_minutes: float) -> torch.device:
    """Join torchrun's process group and return this rank's device; without torchrun, ``device``.

    Args:
        device: the run's device, "cpu" (gloo) or "cuda" (NCCL; each rank takes
            ``cuda:LOCAL_RANK``). A numbered CUDA device is refused with several ranks: they
            would share it.
        timeout_minutes: how long any collective waits for the other ranks (see the module
            docstring). It must cover the longest stretch one rank works alone: a checkpoint
            or a rendered video written by rank 0, the first kernel compilation.
    """
    global _host_group
    dev = torch.device(device)
    if not launched():
        return dev
    if timeout_minutes <= 0:
        raise ValueError(f"the collective timeout must be > 0 minutes, got {timeout_minutes}")
    missing = [v for v in LAUNCH_VARIABLES if v not in os.environ]
    if missing:
        raise RuntimeError(
            f"WORLD_SIZE is set but {', '.join(missing)} not: start the job with torchrun"
        )
    world, local = int(os.environ["WORLD_SIZE"]), int(os.environ["LOCAL_RANK"])
    if dev.type == "cuda":
        if dev.index is not None and world > 1:
            raise ValueError(
                f"device={device!r} with {world} ranks: each rank takes cuda:LOCAL_RANK; use device=cuda"
            )
        if not torch.cuda.is_available() or local >= torch.cuda.device_count():
            raise RuntimeError(f"the rank with LOCAL_RANK={local} needs a CUDA device of that index; "
                               f"{torch.cuda.device_count()} visible")  # fmt: skip
        dev = torch.device("cuda", local if dev.index is None else dev.index)
        torch.cuda.set_device(dev)
    elif dev.type != "cpu":
        raise ValueError(f"device={device!r}: the ranks run on cpu (gloo) or cuda (NCCL)")
    backend = "nccl" if dev.type == "cuda" else "gloo"
    if initialised():
        if dist.get_backend() != backend:
            raise RuntimeError(
                f"the process group runs {dist.get_backend()}, but device={device!r} needs {backend}"
            )
        return dev
    # torch.distributed.nn binds group.WORLD into default arguments when it is first imported,
    # which the first optimizer does (through torch._dynamo). Imported after the group exists,
    # those defaults keep it alive past destroy_process_group, and gloo's worker threads then
    # race the interpreter's exit: an abort after a run that passed. Imported now, they bind None.
    importlib.import_module("torch.distributed.nn.functional")

    timeout = datetime.timedelta(minutes=timeout_minutes)
    dist.init_process_group(backend, timeout=timeout)
    # host-side decisions (the wall-clock budget) go through gloo, so they never wait for the GPU
    _host_group = dist.new_group(backend="gloo", timeout=timeout) if backend == "nccl" else None
    return dev


def teardown() -> None:
    """Leave the process group (if any). Call it only after a run that ended on every rank."""
    global _host_group
    if initialised():
        dist.destroy_process_group()
    _host_group = None


def rank_seed(seed: int) -> int:
    """This rank's seed: ``seed`` itself on rank 0 (a single process's), on every other rank one
    mixed from ``(seed, rank)``, so no rank of one run replays a rank of a run of another seed."""
    if rank() == 0:
        return seed
    return int(np.random.SeedSequence([seed, rank()]).generate_state(1)[0]) % (2**31 - 1)


def _comm_device() -> torch.device:
    """Where the tensors of the scalar collectives live: NCCL reduces CUDA tensors, gloo CPU ones."""
    return (
        torch.device("cuda", torch.cuda.current_device())
        if dist.get_backend() == "nccl"
        else torch.device("cpu")
    )


def all_reduce_sum_(tensor: torch.Tensor) -> torch.Tensor:
    """Sum ``tensor`` over the ranks, in place; returns it."""
    if world_size() > 1:
        dist.all_reduce(tensor, op=dist.ReduceOp.SUM)
    return tensor


def all_reduce_mean_(tensor: torch.Tensor) -> torch.Tensor:
    """Average ``tensor`` over the ranks, in place; returns it."""
    if world_size() > 1:
        dist.all_reduce(tensor, op=dist.ReduceOp.SUM)
        tensor.div_(world_size())
    return tensor


def barrier() -> None:
    """Wait until every rank is here (on the host)."""
    if world_size() > 1:
        dist.barrier(group=_host_group)


@contextlib.contextmanager
def rank0_first() -> Iterator[None]:
    """Rank 0 runs the block first, then the other ranks together: whatever it caches on disk
    (a user object's convex parts, its grasps) the others then read instead of writing the same
    files at the same time."""
    if world_size() > 1 and not is_main():
        barrier()
    yield
    if world_size() > 1 and is_main():
        barrier()


def rank0_decides(flag: bool) -> bool:
    """Rank 0's ``flag`` on every rank (e.g. whether its clock says the time budget is spent).

    A host-side broadcast (gloo), so it never waits for queued GPU work."""
    if world_size() == 1:
        return flag
    value = torch.tensor([float(flag)])
    if _host_group is None and dist.get_backend() == "nccl":
        value = value.to(_comm_device())
    dist.broadcast(value, src=0, group=_host_group)
    return bool(value.item())


def pooled_mean_var(x: torch.Tensor, *, dim: int | None = None,
                    unbiased: bool = False) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:  # fmt: skip
    """Mean, variance and count of ``x`` over every rank's rows, as of their concatenation.

    ``dim=None``: over all elements (0-d results); else over that dimension. ``unbiased``:
    the variance divides by count − 1 (``Tensor.std``'s default), else by count. Sums of ``x``
    and ``x²`` are taken in float64 and summed over the ranks (one all-reduce), so the result
    equals the statistics of the concatenated data to float32 precision. Results in ``x``'s
    dtype (the count in float64).
    """
    x64 = x.detach().to(torch.float64)
    n = x64.numel() if dim is None else x64.shape[dim]
    sums = x64.sum() if dim is None else x64.sum(dim)
    squares = x64.square().sum() if dim is None else x64.square().sum(dim)
    count = torch.full((1,), float(n), dtype=torch.float64, device=x.device)
    packed = all_reduce_sum_(torch.cat([count, sums.reshape(-1), squares.reshape(-1)]))
    count, width = packed[0], sums.numel()
    mean = packed[1 : 1 + width] / count
    var = (packed[1 + width :] / count - mean.square()).clamp_min(0.0)
    if unbiased:
        var = var * count / (count - 1).clamp_min(1.0)
    shape = sums.shape
    return mean.reshape(shape).to(x.dtype), var.reshape(shape).to(x.dtype), count


class FlatGradients:
    """The gradients of ``params`` as views of one flat buffer, averaged over the ranks in one all-reduce.

    Each parameter's ``.grad`` is set, once, to its slice of the buffer; backward passes then add
    into it in place, so :meth:`zero_` replaces ``optimizer.zero_grad`` (which would drop the
    views). After :meth:`average_` every rank holds the mean of the ranks' gradients, which
    gradient clipping and the optimizer then read. The buffer's address never changes, so a
    captured CUDA graph of the minibatch step (backward, all-reduce, clipping, optimizer) stays
    valid: NCCL's collectives can be captured in CUDA graphs.
    """

    def __init__(self, params: Sequence[torch.nn.Parameter]) -> None:
        params = list(params)
        if not params:
            raise ValueError("FlatGradients needs at least one parameter")
        kinds = {(p.dtype, p.device) for p in params}
        if len(kinds) != 1:
            raise ValueError(
                f"FlatGradients needs parameters of one dtype on one device, got {sorted(map(str, kinds))}"
            )
        self.flat = torch.zeros(
            sum(p.numel() for p in params), dtype=params[0].dtype, device=params[0].device
        )
        offset = 0
        for p in params:
            p.grad = self.flat[offset : offset + p.numel()].view_as(p)
            offset += p.numel()

    def zero_(self) -> None:
        self.flat.zero_()

    def average_(self) -> None:
        """Replace every rank's gradient by the mean over the ranks."""
        all_reduce_mean_(self.flat)


class AveragedGradients:
    """Zeroing and averaging the gradients of one optimizer's ``params``, whatever the world size.

    One process: ``optimizer.zero_grad(set_to_none=True)`` and no averaging, exactly as a
    learner without this class. Several ranks: a :class:`FlatGradients` buffer, zeroed in place
    and averaged in one all-reduce. Call :meth:`zero_` before the backward pass and
    :meth:`average_` after it, before clipping.

    A parameter that receives no gradient in a step keeps a zero one with several ranks (not
    None): Adam then decays its moments, and it stays where it is as long as it never had a
    gradient.
    """

    def __init__(
        self, optimizer: torch.optim.Optimizer, params: Iterable[torch.nn.Parameter]
    ) -> None:
        self.optimizer = optimizer
        trained = [p for p in params if p.requires_grad]
        self.flat = FlatGradients(trained) if world_size() > 1 else None

    def zero_(self) -> None:
        if self.flat is None:
            self.optimizer.zero_grad(set_to_none=True)
        else:
            self.flat.zero_()

    def average_(self) -> None:
        if self.flat is not None:
            self.flat.average_()


def mean_over_ranks(metrics: Mapping[str, torch.Tensor | float]) -> dict[str, torch.Tensor | float]:
    """Each metric over the ranks, NaN-aware, as of one process on the union of their batches.

    Counts (:data:`COUNT_METRICS`) are summed. The means over finished episodes (names starting
    with ``episode_``) are weighted by each rank's ``episodes``. Every other metric is averaged
    over the ranks where it is finite (NaN where none is); the losses and the gradient norm
    (:data:`STRICT_METRICS`) are NaN where any rank's is not finite.

    One process: ``metrics`` unchanged. Several: 0-d float64 CPU tensors. Every rank must pass
    the same names (the same stage does)."""
    if world_size() == 1:
        return dict(metrics)
    names = sorted(metrics)
    device = _comm_device()
    values = torch.stack(
        [torch.as_tensor(metrics[k]).detach().reshape(()).to(device, torch.float64) for k in names]
    )
    episodes = torch.as_tensor(metrics.get("episodes", 1.0)).detach().reshape(()).to(device, torch.float64)
    weights = torch.stack([episodes if k.startswith("episode_") else torch.ones((), dtype=torch.float64, device=device)
                           for k in names])  # fmt: skip
    finite = torch.isfinite(values)
    weights = torch.where(finite, weights, 0.0)
    packed = all_reduce_sum_(torch.cat([torch.where(finite, values * weights, 0.0), weights, (~finite).double()]))
    sums, counts, bad = packed.cpu().split(len(names))
    means = torch.where(counts > 0, sums / counts.clamp_min(1e-12), math.nan)
    out = {}
    for i, name in enumerate(names):
        if name in COUNT_METRICS:
            out[name] = sums[i]
        elif name.startswith(STRICT_METRICS) and bad[i] > 0:
            out[name] = torch.tensor(math.nan, dtype=torch.float64)
        else:
            out[name] = means[i]
    return out


def _broadcast_(tensor: torch.Tensor) -> None:
    """Rank 0's ``tensor`` in place, through a carrier where the backend cannot take it as it is:
    bool (not every backend broadcasts it) and, under NCCL, a CPU tensor (e.g. an optimizer's
    step count)."""
    device = _comm_device()
    if tensor.dtype != torch.bool and tensor.device == device:
        dist.broadcast(tensor, src=0)
        return
    carrier = tensor.to(device, torch.uint8 if tensor.dtype == torch.bool else tensor.dtype)
    dist.broadcast(carrier, src=0)
    tensor.copy_(carrier.to(tensor.device, tensor.dtype))


def broadcast_tensors_(tensors: Iterable[torch.Tensor]) -> None:
    """Overwrite ``tensors`` with rank 0's, in place (DDP's start: every rank begins from the
    same networks, whatever its own initialisation drew)."""
    if world_size() == 1:
        return
    with torch.no_grad():
        for t in tensors:
            _broadcast_(t.data)


def check_same(tensors: Mapping[str, torch.Tensor], *, what: str) -> None:
    """Raise on every rank unless every rank's ``tensors`` equal rank 0's bit for bit.

    A check (it broadcasts every tensor): the data-parallel learners keep the ranks identical
    by construction, and this verifies that they do. Every rank must pass the same names.
    """
    if world_size() == 1:
        return
    differ = []
    for name, t in tensors.items():
        mine = t.detach()
        theirs = mine.clone()
        _broadcast_(theirs)
        if not torch.equal(mine, theirs):
            differ.append(name)
    count = all_reduce_sum_(torch.tensor([float(len(differ))], device=_comm_device()))
    if count.item() > 0:
        mine = f"; on rank {rank()}: {', '.join(differ[:5])}" if differ else ""
        raise RuntimeError(
            f"ranks diverged ({what}): {int(count.item())} tensor(s) differ from rank 0's{mine}"
        )
