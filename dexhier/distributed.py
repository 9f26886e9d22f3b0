"""Data-parallel training on ``torch.distributed``, one process per device, as torchrun starts it.

torchrun sets ``WORLD_SIZE``, ``RANK`` and ``LOCAL_RANK``; :func:`init` reads them, joins the
process group (NCCL for CUDA, gloo for the CPU) and gives the rank its device
(``cuda:LOCAL_RANK``). Without torchrun nothing is initialised, :func:`world_size` is 1 and every
helper here leaves its input as it is, so a single process trains exactly as it would without
this module.

The helpers are what the learners and the loop reduce across ranks: sums of tensors
(:func:`all_reduce_sum_`), moments of data spread over the ranks (:func:`pooled_mean_var`),
the gradient of one flat buffer (:class:`FlatGradients`), rank 0's decisions
(:func:`rank0_decides`), and checks that every rank holds rank 0's tensors
(:func:`broadcast_tensors_`, :func:`check_same`).

Faults. Every collective waits at most the ``timeout`` given to :func:`init`. A rank that dies
(an exception, a kill) ends with a non-zero status, and torchrun's agent then stops the other
ranks; a rank that hangs makes the others' next collective fail once the timeout has passed
(NCCL: its watchdog aborts the communicator and ends the process, torch's default
``TORCH_NCCL_ASYNC_ERROR_HANDLING``; gloo: the collective raises). Either way the job stops,
with the failing rank's error in torchrun's report, rather than waiting forever.
"""

from __future__ import annotations

import datetime
import os
from collections.abc import Iterable, Sequence

import torch
import torch.distributed as dist

LAUNCH_VARIABLES = ("WORLD_SIZE", "RANK", "LOCAL_RANK")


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
    dev = torch.device(device)
    if not launched():
        return dev
    if timeout_minutes <= 0:
        raise ValueError(f"the collective timeout must be > 0 minutes, got {timeout_minutes}")
    missing = [v for v in LAUNCH_VARIABLES if v not in os.environ]
    if missing:
        raise RuntimeError(f"WORLD_SIZE is set but {', '.join(missing)} not: start the job with torchrun")
    world, local = int(os.environ["WORLD_SIZE"]), int(os.environ["LOCAL_RANK"])
    if dev.type == "cuda":
        if dev.index is not None and world > 1:
            raise ValueError(f"device={device!r} with {world} ranks: each rank takes cuda:LOCAL_RANK; use device=cuda")
        if not torch.cuda.is_available() or local >= torch.cuda.device_count():
            raise RuntimeError(f"rank with LOCAL_RANK={local} needs a CUDA device of that index; "
                               f"{torch.cuda.device_count()} visible")  # fmt: skip
        dev = torch.device("cuda", local)
        torch.cuda.set_device(dev)
    elif dev.type != "cpu":
        raise ValueError(f"device={device!r}: several ranks run on cpu (gloo) or cuda (NCCL)")
    backend = "nccl" if dev.type == "cuda" else "gloo"
    if initialised():
        if dist.get_backend() != backend:
            raise RuntimeError(f"the process group runs {dist.get_backend()}, but device={device!r} needs {backend}")
        return dev
    dist.init_process_group(backend, timeout=datetime.timedelta(minutes=timeout_minutes))
    return dev


def teardown() -> None:
    """Leave the process group (if any)."""
    if initialised():
        dist.destroy_process_group()


def rank_seed(seed: int) -> int:
    """This rank's seed: ``seed`` on rank 0, a distinct one on every other rank (its own worlds)."""
    return (seed + 1_000_003 * rank()) % (2**31 - 1) if rank() else seed


def _comm_device() -> torch.device:
    """Where the tensors of the scalar collectives live: NCCL reduces CUDA tensors, gloo CPU ones."""
    return torch.device("cuda", torch.cuda.current_device()) if dist.get_backend() == "nccl" else torch.device("cpu")


def all_reduce_sum_(tensor: torch.Tensor) -> torch.Tensor:
    """Sum ``tensor`` over the ranks, in place; returns it."""
    if world_size() > 1:
        dist.all_reduce(tensor, op=dist.ReduceOp.SUM)
    return tensor


def barrier() -> None:
    """Wait until every rank is here."""
    if world_size() > 1:
        dist.barrier()


def rank0_decides(flag: bool) -> bool:
    """Rank 0's ``flag`` on every rank (e.g. whether its clock says the time budget is spent)."""
    if world_size() == 1:
        return flag
    value = torch.tensor([float(flag)], device=_comm_device())
    dist.broadcast(value, src=0)
    return bool(value.item())


def pooled_mean_var(x: torch.Tensor, *, dim: int | None = None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Mean, variance (biased) and count of ``x`` over every rank's rows, as of their concatenation.

    ``dim=None``: over all elements (0-d results); else over that dimension. Sums of ``x`` and
    ``x²`` are taken in float64 and summed over the ranks (one all-reduce), so the result
    equals the statistics of the concatenated data to float32 precision.
    """
    x64 = x.detach().to(torch.float64)
    n = x64.numel() if dim is None else x64.shape[dim]
    sums = x64.sum() if dim is None else x64.sum(dim)
    squares = x64.square().sum() if dim is None else x64.square().sum(dim)
    packed = torch.cat([torch.full((1,), float(n), dtype=torch.float64, device=x.device), sums.reshape(-1),
                        squares.reshape(-1)])  # fmt: skip
    all_reduce_sum_(packed)
    count, width = packed[0], sums.numel()
    mean = packed[1:1 + width] / count
    var = (packed[1 + width:] / count - mean.square()).clamp_min(0.0)
    shape = sums.shape
    return mean.reshape(shape).to(x.dtype), var.reshape(shape).to(x.dtype), count


class FlatGradients:
    """The gradients of ``params`` as views of one flat buffer, averaged over the ranks in one all-reduce.

    Each parameter's ``.grad`` is set, once, to its slice of the buffer; backward passes then add
    into it in place, so :meth:`zero_` replaces ``optimizer.zero_grad`` (which would drop the
    views). After :meth:`average_` every rank holds the mean of the ranks' gradients, which
    gradient clipping and the optimizer then read. The buffer's address never changes, so the
    backward pass and the optimizer step can each be a captured CUDA graph, with the
    all-reduce (never captured) between them.
    """

    def __init__(self, params: Sequence[torch.nn.Parameter]) -> None:
        params = list(params)
        if not params:
            raise ValueError("FlatGradients needs at least one parameter")
        dtypes = {p.dtype for p in params} | {p.device for p in params}
        if len(dtypes) != 2:
            raise ValueError(f"FlatGradients needs parameters of one dtype on one device, got {sorted(map(str, dtypes))}")
        self.flat = torch.zeros(sum(p.numel() for p in params), dtype=params[0].dtype, device=params[0].device)
        offset = 0
        for p in params:
            p.grad = self.flat[offset:offset + p.numel()].view_as(p)
            offset += p.numel()

    def zero_(self) -> None:
        self.flat.zero_()

    def average_(self) -> None:
        """Replace every rank's gradient by the mean over the ranks."""
        all_reduce_sum_(self.flat).div_(world_size())


def broadcast_tensors_(tensors: Iterable[torch.Tensor]) -> None:
    """Overwrite ``tensors`` with rank 0's, in place (DDP's start: every rank begins from the
    same networks, whatever its own initialisation drew)."""
    if world_size() == 1:
        return
    for t in tensors:
        with torch.no_grad():
            dist.broadcast(t.data, src=0)


def check_same(tensors: dict[str, torch.Tensor], *, what: str) -> None:
    """Raise on every rank unless every rank's ``tensors`` equal rank 0's bit for bit.

    A debugging aid (it broadcasts every tensor): the data-parallel learners keep the ranks
    identical by construction, and this checks that they do.
    """
    if world_size() == 1:
        return
    differ = []
    for name, t in tensors.items():
        mine = t.detach()
        theirs = mine.clone()
        dist.broadcast(theirs, src=0)
        if not torch.equal(mine, theirs):
            differ.append(name)
    count = torch.tensor([float(len(differ))], device=_comm_device())
    all_reduce_sum_(count)
    if count.item() > 0:
        mine = f"; on rank {rank()}: {', '.join(differ[:5])}" if differ else ""
        raise RuntimeError(f"ranks diverged ({what}): {int(count.item())} tensor(s) differ from rank 0's{mine}")
