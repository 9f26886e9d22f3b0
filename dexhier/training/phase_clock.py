"""Collection / update split of a training iteration on the GPU timeline."""

from __future__ import annotations

import time

import torch

__all__ = ["PhaseClock"]


class PhaseClock:
    """Wall time of an iteration split into collection and update, without a host sync.

    The collection hands over its batch before the GPU has finished it (no host sync in the
    step), so host timestamps would book the collection's GPU tail to the update. On CUDA the
    split comes from events on the stream instead: collection = its first kernel's queue
    position to the batch-ready mark, update = from there to the stop. ``stop`` (which waits for
    the GPU) is called only at log points; the events of the other iterations are never read.

    Args:
        device: the device whose current stream is timed; off CUDA the split is host wall time.

    ``start``, ``mark`` and ``stop`` return host ``time.perf_counter()`` stamps;
    ``phases(t_start, t_mark, t_stop)`` gives ``(collect_s, update_s)``.

    Example:
        >>> clock = PhaseClock(torch.device("cpu"))
        >>> t0 = clock.start(); t1 = clock.mark(); t2 = clock.stop()
        >>> collect_s, update_s = clock.phases(t0, t1, t2)
        >>> collect_s >= 0 and update_s >= 0
        True
    """

    def __init__(self, device: torch.device) -> None:
        self.cuda = device.type == "cuda"
        self.stream = torch.cuda.current_stream(device) if self.cuda else None
        self.events = [torch.cuda.Event(enable_timing=True) for _ in range(3)] if self.cuda else None

    def _at(self, i: int) -> float:
        if self.cuda:
            self.events[i].record(self.stream)
        return time.perf_counter()

    def start(self) -> float:
        return self._at(0)

    def mark(self) -> float:
        return self._at(1)

    def stop(self) -> float:
        self._at(2)
        if self.cuda:
            self.events[2].synchronize()
        return time.perf_counter()

    def phases(self, t_collect: float, t_update: float, now: float) -> tuple[float, float]:
        """(collect_s, update_s): GPU-timeline on CUDA, host wall time elsewhere."""
        if not self.cuda:
            return t_update - t_collect, now - t_update
        e0, e1, e2 = self.events
        return 1e-3 * e0.elapsed_time(e1), 1e-3 * e1.elapsed_time(e2)
