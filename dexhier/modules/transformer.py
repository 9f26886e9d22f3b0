"""A small pre-norm transformer that summarises a sequence of feature vectors into one vector.

Shared by the student skill and the state estimator. Written with plain ``nn.Linear`` and
``scaled_dot_product_attention`` (no fused fast path), so it traces cleanly with
``torch.export`` for deployment.

Example:
    >>> import torch
    >>> enc = SequenceEncoder(in_dim=64, max_steps=30, d_model=32, num_heads=4)
    >>> enc(torch.zeros(2, 30, 64)).shape
    torch.Size([2, 32])
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F


class _Block(nn.Module):
    def __init__(self, d_model: int, num_heads: int, ff_dim: int):
        super().__init__()
        self.num_heads = num_heads
        self.norm1, self.norm2 = nn.LayerNorm(d_model), nn.LayerNorm(d_model)
        self.qkv = nn.Linear(d_model, 3 * d_model)
        self.proj = nn.Linear(d_model, d_model)
        self.ff = nn.Sequential(nn.Linear(d_model, ff_dim), nn.GELU(), nn.Linear(ff_dim, d_model))

    def forward(self, x: torch.Tensor, *, first_only: bool = False) -> torch.Tensor:
        """``[B, T, d] -> [B, T, d]``; with ``first_only`` only token 0's output, ``[B, 1, d]``.

        ``first_only`` is for the last block, whose other outputs nobody reads: token 0 alone
        queries every token's keys and values, and only it goes through the projection and the
        feed-forward (the same numbers, about half the block's work).
        """
        b, t, d = x.shape
        h, dh = self.norm1(x), d // self.num_heads
        if first_only:
            w, bias = self.qkv.weight, self.qkv.bias
            q = F.linear(h[:, :1], w[:d], bias[:d]).reshape(b, 1, self.num_heads, dh)
            k, v = F.linear(h, w[d:], bias[d:]).reshape(b, t, 2, self.num_heads, dh).unbind(2)
            x = x[:, :1]
        else:
            q, k, v = self.qkv(h).reshape(b, t, 3, self.num_heads, dh).unbind(2)
        att = F.scaled_dot_product_attention(q.transpose(1, 2), k.transpose(1, 2), v.transpose(1, 2))
        x = x + self.proj(att.transpose(1, 2).reshape(b, x.shape[1], d))
        return x + self.ff(self.norm2(x))


class SequenceEncoder(nn.Module):
    """Transformer over ``[B, T, in_dim]`` summarised by a learned token.

    The summary token is prepended to the sequence; the output is its final state,
    ``[B, d_model]``. It reads the sequence alone, so the student's encoding (and its z) cannot
    depend on the commanded axis. Sequences shorter than ``max_steps`` use the first positional
    embeddings.

    Args:
        in_dim: per-step feature width.
        max_steps: longest sequence (size of the learned positional embedding).
        d_model, num_heads, num_layers, ff_dim: transformer sizes (``d_model`` divisible by
            ``num_heads``).
    """

    def __init__(
        self,
        *,
        in_dim: int,
        max_steps: int,
        d_model: int = 64,
        num_heads: int = 4,
        num_layers: int = 2,
        ff_dim: int = 128,
    ):
        super().__init__()
        if d_model % num_heads:
            raise ValueError(f"d_model={d_model} must be divisible by num_heads={num_heads}")
        self.embed = nn.Linear(in_dim, d_model)
        self.position = nn.Parameter(torch.zeros(1, max_steps, d_model))
        nn.init.normal_(self.position, std=0.02)
        self.summary = nn.Parameter(torch.zeros(1, 1, d_model))
        self.blocks = nn.ModuleList(_Block(d_model, num_heads, ff_dim) for _ in range(num_layers))
        self.norm = nn.LayerNorm(d_model)

    def forward(self, seq: torch.Tensor) -> torch.Tensor:
        steps = seq.shape[1]
        tokens = self.embed(seq) + self.position[:, :steps]
        x = torch.cat([self.summary.expand(seq.shape[0], 1, -1), tokens], dim=1)
        for i, block in enumerate(self.blocks):
            x = block(x, first_only=i == len(self.blocks) - 1)  # only the summary token is read
        return self.norm(x[:, 0])
