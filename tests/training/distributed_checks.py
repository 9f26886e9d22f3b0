"""The helpers of ``dexhier.distributed`` on two gloo ranks; exits non-zero on the first failure.

python -m torch.distributed.run --standalone --nproc-per-node 2 tests/training/distributed_checks.py
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from pathlib import Path

import torch
from torch import nn

from dexhier import distributed


def main() -> None:
    assert distributed.init("cpu", timeout_minutes=1) == torch.device("cpu")
    rank, ranks = distributed.rank(), distributed.world_size()
    assert ranks == 2, ranks
    # moments of rows spread unevenly over the ranks: those of their concatenation
    rows = torch.linspace(-1.0, 3.0, 14).reshape(7, 2).square()
    mine = rows[:3] if rank == 0 else rows[3:]
    mean, var, count = distributed.pooled_mean_var(mine, dim=0)
    torch.testing.assert_close(mean, rows.mean(0))
    torch.testing.assert_close(var, rows.var(0, unbiased=False))
    assert count.item() == 7
    _, var, _ = distributed.pooled_mean_var(mine, unbiased=True)
    torch.testing.assert_close(var, rows.var())
    # metrics: means over the finite values; a loss that is not finite anywhere is NaN everywhere
    nan = float("nan")
    out = distributed.mean_over_ranks({"reward": torch.tensor(float(rank)), "episode_reward": nan if rank else 3.0,
                                       "loss_critic": nan if rank else 1.0, "success": nan})  # fmt: skip
    assert out["reward"] == 0.5 and out["episode_reward"] == 3.0, out
    assert math.isnan(out["loss_critic"]) and math.isnan(out["success"]), out
    # counts add up; the episode means are weighted by each rank's finished episodes
    out = distributed.mean_over_ranks({"episodes": torch.tensor(1.0 + 2 * rank), "info/sim_faults": rank + 1.0,
                                       "episode_length": 10.0 + 10 * rank})  # fmt: skip
    assert (out["episodes"], out["info/sim_faults"], out["episode_length"]) == (4.0, 3.0, 17.5), out
    # gradients: every rank holds the mean of the ranks' gradients
    torch.manual_seed(rank)  # each rank its own initialisation ...
    net = nn.Linear(3, 2)
    distributed.broadcast_tensors_(net.parameters())  # ... and then rank 0's
    inputs = [torch.arange(3.0) + 1, torch.arange(3.0) - 5]
    expected = []
    for x in inputs:
        net.zero_grad(set_to_none=True)
        net(x).square().sum().backward()
        expected.append(torch.cat([p.grad.reshape(-1) for p in net.parameters()]))
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    grads = distributed.AveragedGradients(optimizer, net.parameters())
    grads.zero_()
    net(inputs[rank]).square().sum().backward()
    grads.average_()
    torch.testing.assert_close(
        torch.cat([p.grad.reshape(-1) for p in net.parameters()]), sum(expected) / 2
    )
    assert net.weight.grad.data_ptr() == grads.flat.flat.data_ptr()  # views of the one flat buffer
    # rank 0 decides; every rank has its own seed, rank 0 a single process's
    assert distributed.rank0_decides(rank == 0) is True
    assert (distributed.rank_seed(7) == 7) == (rank == 0) and distributed.rank_seed(
        7
    ) != distributed.rank_seed(8)
    # the check of the ranks' state passes on equal tensors and fails on every rank otherwise
    flags = torch.tensor([True, rank == 0])
    distributed.broadcast_tensors_([flags])
    assert flags.tolist() == [True, True]
    distributed.check_same({"w": net.weight, "flags": flags}, what="equal")
    try:
        distributed.check_same(
            {"w": torch.full((2,), float(rank)), "same": torch.ones(1)}, what="probe"
        )
    except RuntimeError as err:
        assert "ranks diverged (probe): 1 tensor(s)" in str(err), err
        assert ("on rank 1: w" in str(err)) == (rank == 1), err
    else:
        raise AssertionError("check_same passed on differing tensors")
    # rank 0 runs a rank0_first block (writing a cache) before the other ranks enter theirs
    marker = Path(tempfile.gettempdir()) / f"dexhier-rank0-first-{os.environ['MASTER_PORT']}"
    with distributed.rank0_first():
        if rank == 0:
            time.sleep(0.5)
            marker.write_text("cached")
        else:
            assert marker.read_text() == "cached", "rank 1 entered its block before rank 0 left its own"
    distributed.barrier()
    if rank == 0:
        marker.unlink()
    # leaving the group ends gloo's worker threads (the optimizer above imported torch._dynamo,
    # whose modules must not keep the group alive): left running, they race the exit and abort it
    distributed.teardown()
    tasks = Path("/proc/self/task")
    if tasks.is_dir():
        threads = [(t / "comm").read_text().strip() for t in tasks.iterdir()]
        assert not [n for n in threads if n.startswith("pt_gloo")], threads
    print(f"rank {rank}: checks passed")


if __name__ == "__main__":
    main()
