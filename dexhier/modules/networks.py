"""The one MLP builder and activation lookup used by every network in dexhier.modules.

Example:
    >>> import torch
    >>> net = build_mlp(10, [64, 32], 4, activation="elu")
    >>> net(torch.zeros(2, 10)).shape
    torch.Size([2, 4])
"""

from __future__ import annotations

from collections.abc import Sequence

from torch import nn

ACTIVATIONS: dict[str, type[nn.Module]] = {
    "elu": nn.ELU,
    "relu": nn.ReLU,
    "tanh": nn.Tanh,
    "gelu": nn.GELU,
    "silu": nn.SiLU,
}


def check_activation(name: str, *, field: str = "activation") -> None:
    """Raise a clear ``ValueError`` when ``name`` is not a known activation."""
    if name not in ACTIVATIONS:
        raise ValueError(f"{field}={name!r} is not supported; choose one of {sorted(ACTIVATIONS)}")


def check_widths(widths: Sequence[int], *, field: str) -> None:
    """Raise a clear ``ValueError`` when a list of layer widths is empty or non-positive."""
    if len(widths) == 0 or any(int(w) < 1 for w in widths):
        raise ValueError(f"{field} must be a non-empty list of positive widths, got {widths!r}")


def build_mlp(
    in_dim: int,
    hidden: Sequence[int],
    out_dim: int | None,
    *,
    activation: str = "elu",
    final_activation: str | None = None,
) -> nn.Sequential:
    """A multilayer perceptron ``in_dim → hidden… → out_dim``.

    Args:
        in_dim: input width.
        hidden: hidden layer widths, each followed by ``activation``.
        out_dim: output width of a final linear layer; ``None`` ends at the last hidden layer.
        activation: name in :data:`ACTIVATIONS`.
        final_activation: optional activation after the output layer (e.g. ``"tanh"``).
    """
    check_activation(activation)
    layers: list[nn.Module] = []
    width = in_dim
    for h in hidden:
        layers += [nn.Linear(width, int(h)), ACTIVATIONS[activation]()]
        width = int(h)
    if out_dim is not None:
        layers.append(nn.Linear(width, out_dim))
    if final_activation is not None:
        check_activation(final_activation, field="final_activation")
        layers.append(ACTIVATIONS[final_activation]())
    return nn.Sequential(*layers)
