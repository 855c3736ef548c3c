"""A small fully convolutional UNet, in 2D (occupancy maps) or 3D (voxel workspaces).

Every layer is a convolution, so the network runs on any grid size; inputs are padded to a
multiple of ``2**depth`` and the output cropped back. The last layer is linear (logits), unlike
HARP's network, which batch-normalised and leaky-ReLU'd its "logits".
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from sharp_mj.core.exceptions import ArgumentError


def _conv(dims: int) -> type[nn.Module]:
    return nn.Conv2d if dims == 2 else nn.Conv3d


def _norm(dims: int) -> type[nn.Module]:
    return nn.BatchNorm2d if dims == 2 else nn.BatchNorm3d


class _Block(nn.Sequential):
    def __init__(self, dims: int, c_in: int, c_out: int) -> None:
        conv, norm = _conv(dims), _norm(dims)
        super().__init__(
            conv(c_in, c_out, 3, padding=1, bias=False),
            norm(c_out),
            nn.ReLU(inplace=True),
            conv(c_out, c_out, 3, padding=1, bias=False),
            norm(c_out),
            nn.ReLU(inplace=True),
        )


class UNet(nn.Module):
    """UNet with ``depth`` down/up levels and ``base * 2**level`` channels per level.

    Args:
        in_channels: Input channels.
        base: Channels of the first level.
        depth: Number of downsampling steps.
        dims: 2 for images, 3 for voxel grids.
    """

    def __init__(
        self, *, in_channels: int = 2, base: int = 16, depth: int = 4, dims: int = 2
    ) -> None:
        super().__init__()
        if dims not in (2, 3):
            raise ArgumentError(f"dims must be 2 or 3, got {dims}")
        if depth < 1 or base < 1 or in_channels < 1:
            raise ArgumentError("in_channels, base and depth must be >= 1")
        self.config = {"in_channels": in_channels, "base": base, "depth": depth, "dims": dims}
        self.dims, self.depth = dims, depth
        widths = [base * 2**k for k in range(depth + 1)]
        self.down = nn.ModuleList([_Block(dims, in_channels, widths[0])])
        self.down.extend(_Block(dims, widths[k], widths[k + 1]) for k in range(depth))
        up_conv = nn.ConvTranspose2d if dims == 2 else nn.ConvTranspose3d
        self.up = nn.ModuleList(
            up_conv(widths[k + 1], widths[k], 2, stride=2) for k in reversed(range(depth))
        )
        self.merge = nn.ModuleList(
            _Block(dims, 2 * widths[k], widths[k]) for k in reversed(range(depth))
        )
        self.head = _conv(dims)(widths[0], 1, 1)
        self.pool = nn.MaxPool2d(2) if dims == 2 else nn.MaxPool3d(2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits ``(N, 1, *spatial)`` for input ``(N, C, *spatial)`` of any spatial size."""
        spatial = x.shape[2:]
        multiple = 2**self.depth
        pad: list[int] = []
        for n in reversed(spatial):
            pad += [0, (-n) % multiple]
        x = F.pad(x, pad)
        skips = []
        for k, block in enumerate(self.down):
            x = block(x if k == 0 else self.pool(x))
            skips.append(x)
        x = skips.pop()
        for up, merge in zip(self.up, self.merge, strict=True):
            x = merge(torch.cat([up(x), skips.pop()], dim=1))
        logits = self.head(x)
        crop = (slice(None), slice(None), *(slice(0, n) for n in spatial))
        return logits[crop]


def infer(network: UNet, x: torch.Tensor) -> torch.Tensor:
    """``sigmoid(network(x))`` computed the same way, to the bit, on any machine: one thread,
    and torch's own convolutions instead of oneDNN's, whose blocking follows the CPU's caches
    (with two threads, or with oneDNN, L1's critical-region probabilities differed in their
    last bits from one thread's)."""
    threads, onednn = torch.get_num_threads(), torch.backends.mkldnn.enabled
    torch.set_num_threads(1)
    torch.backends.mkldnn.enabled = False  # type: ignore[assignment]
    try:
        with torch.inference_mode():
            return torch.sigmoid(network(x))
    finally:
        torch.set_num_threads(threads)
        torch.backends.mkldnn.enabled = onednn  # type: ignore[assignment]
