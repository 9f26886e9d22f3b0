"""The depth CNN: one segmented depth frame ``[B, 1, H, W]`` → a 32-D embedding.

Layout: Conv 1→8 (k7 s2), 8→16 (k5 s2), 16→32 (k3 s2), 32→32 (k3 s2), global average pool, so
a 40×40 crop goes 20→10→5→3 before pooling. ELU between layers. Any leading batch dimensions are accepted (``[*, 1, H, W]``).

Example:
    >>> import torch
    >>> DepthEncoder(DepthEncoderConfig())(torch.zeros(4, 1, 40, 40)).shape
    torch.Size([4, 32])
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict.nn import TensorDictModule
from torch import nn

from dexhier import keys
from dexhier.modules.networks import ACTIVATIONS, check_activation


@dataclass
class DepthEncoderConfig:
    """Depth CNN layout.

    Args:
        channels: output channels of each conv layer (input has 1 channel).
        kernels: kernel size of each conv layer (padding is ``k // 2``).
        strides: stride of each conv layer.
        activation: name from ``networks.ACTIVATIONS``.
    """

    channels: tuple[int, ...] = (8, 16, 32, 32)
    kernels: tuple[int, ...] = (7, 5, 3, 3)
    strides: tuple[int, ...] = (2, 2, 2, 2)
    activation: str = "elu"

    def __post_init__(self):
        if not (len(self.channels) == len(self.kernels) == len(self.strides) > 0):
            raise ValueError(
                "channels, kernels and strides must be non-empty and of equal length, got "
                f"{len(self.channels)}, {len(self.kernels)}, {len(self.strides)}"
            )
        for name in ("channels", "kernels", "strides"):
            if min(getattr(self, name)) < 1:
                raise ValueError(f"DepthEncoderConfig.{name} must all be >= 1, got {getattr(self, name)}")
        check_activation(self.activation)

    @property
    def embedding_dim(self) -> int:
        return self.channels[-1]


class DepthEncoder(nn.Module):
    """CNN from depth images ``[*, 1, H, W]`` (metres, 0 = background) to ``[*, C_last]``.

    Args:
        config: a :class:`DepthEncoderConfig`.
    """

    def __init__(self, config: DepthEncoderConfig):
        super().__init__()
        layers: list[nn.Module] = []
        in_ch = 1
        for ch, k, s in zip(config.channels, config.kernels, config.strides, strict=True):
            layers += [nn.Conv2d(in_ch, ch, k, stride=s, padding=k // 2), ACTIVATIONS[config.activation]()]
            in_ch = ch
        self.conv = nn.Sequential(*layers)

    def forward(self, depth: torch.Tensor) -> torch.Tensor:
        lead = depth.shape[:-3]
        features = self.conv(depth.reshape(-1, *depth.shape[-3:]))
        return features.mean(dim=(-2, -1)).reshape(*lead, -1)


def make_depth_embedding_module(config: DepthEncoderConfig | None = None) -> TensorDictModule:
    """TensorDictModule ``depth [B,1,H,W] → depth_embedding [B,32]``.

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> m = make_depth_embedding_module()
        >>> m(TensorDict({"depth": torch.zeros(2, 1, 40, 40)}, [2]))["depth_embedding"].shape
        torch.Size([2, 32])
    """
    return TensorDictModule(
        DepthEncoder(config or DepthEncoderConfig()),
        in_keys=[keys.DEPTH],
        out_keys=[keys.DEPTH_EMBEDDING],
    )
