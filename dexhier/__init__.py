"""DexHier: hierarchical in-hand object reorientation on MuJoCo Warp, with TorchRL."""

__version__ = "0.1.0"
