"""What every classifier module shares: the input convention, the dense head, positions."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


class SeriesModel(nn.Module):
    """A classifier of multichannel series.

    ``forward(x, lengths=None)`` takes ``x`` of shape (batch, time, channels) and returns
    logits of shape (batch, n_classes). ``lengths`` (batch,) gives the number of valid
    leading steps of each series (the rest holds the last valid value, see
    :mod:`classifiers.online`); models that can use it (the LSTM) read their output at the
    last valid step, the others see the held values.

    :param n_channels: input channels C.
    :param length: the series length T the model is built for.
    :param n_classes: output classes.

    Every model keeps its dense layers in ``self.head`` (where the estimator applies L2).
    """

    #: True where per-step scoring can carry a state instead of recomputing the prefix.
    incremental: bool = False

    def __init__(self, n_channels: int, length: int, n_classes: int) -> None:
        super().__init__()
        if n_channels < 1 or length < 1 or n_classes < 2:
            raise ValueError(
                f"need at least 1 channel, 1 time step and 2 classes; got n_channels={n_channels}, "
                f"length={length}, n_classes={n_classes}"
            )
        self.n_channels = n_channels
        self.length = length
        self.n_classes = n_classes

    @property
    def n_params(self) -> int:
        """Number of trainable parameters."""
        return sum(p.numel() for p in self.parameters() if p.requires_grad)

    def check_input(self, x: torch.Tensor, fixed_length: bool) -> None:
        """Refuse an input of the wrong rank, channel count or (for fixed-length models) length."""
        if x.ndim != 3 or x.shape[2] != self.n_channels:
            raise ValueError(
                f"{type(self).__name__} expects input (batch, time, {self.n_channels}), "
                f"got {tuple(x.shape)}"
            )
        if fixed_length and x.shape[1] != self.length:
            raise ValueError(
                f"{type(self).__name__} was built for series of length {self.length}, "
                f"got length {x.shape[1]}"
            )


def dense_head(
    in_features: int, n_layers: int, n_units: int, dropout: float, n_classes: int
) -> nn.Sequential:
    """``n_layers`` hidden dense layers of ``n_units`` (ReLU, dropout), then the output layer.

    ``n_layers`` may be 0: dropout then the output layer alone.
    """
    if n_layers < 0 or (n_layers and n_units < 1):
        raise ValueError(
            f"dense head needs n_layers >= 0 and n_units >= 1, got {n_layers}, {n_units}"
        )
    if not 0.0 <= dropout < 1.0:
        raise ValueError(f"dropout must be in [0, 1), got {dropout}")
    layers: list[nn.Module] = []
    width = in_features
    for _ in range(n_layers):
        layers += [nn.Linear(width, n_units), nn.ReLU(), nn.Dropout(dropout)]
        width = n_units
    if not n_layers:
        layers.append(nn.Dropout(dropout))
    layers.append(nn.Linear(width, n_classes))
    return nn.Sequential(*layers)


class SinePositions(nn.Module):
    """Adds fixed sine/cosine positions to (batch, n, d_model) tokens: any n works, nothing
    is learned. Positions are computed once per sequence length and kept (not saved)."""

    def __init__(self, d_model: int) -> None:
        super().__init__()
        self.d_model = d_model
        self._cache: dict[tuple[int, torch.device], torch.Tensor] = {}

    def table(self, n: int, device: torch.device) -> torch.Tensor:
        """The (n, d_model) positions."""
        pe = self._cache.get((n, device))
        if pe is None:
            # a plain tensor even when first asked for under inference mode, so training can use it
            with torch.inference_mode(False), torch.no_grad():
                pos = torch.arange(n, device=device, dtype=torch.float32)[:, None]
                step = torch.arange(0, self.d_model, 2, device=device, dtype=torch.float32)
                div = torch.exp(step * (-math.log(10000.0) / self.d_model))
                pe = torch.zeros(n, self.d_model, device=device)
                pe[:, 0::2] = torch.sin(pos * div)
                pe[:, 1::2] = torch.cos(pos * div[: self.d_model // 2])
            self._cache[(n, device)] = pe
        return pe

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        return h + self.table(h.shape[1], h.device)


def pad_to_windows(x: torch.Tensor, kernel: int, stride: int) -> torch.Tensor:
    """Pad (batch, channels, time) at the end, repeating the last step, so that windows of
    ``kernel`` steps every ``stride`` steps cover every step (and at least one window fits).

    Short series are handled by construction: a series shorter than ``kernel`` becomes one window.
    """
    t = x.shape[2]
    extra = kernel - t if t < kernel else (-(t - kernel)) % stride
    return F.pad(x, (0, extra), mode="replicate") if extra else x


def clamped_pool(pool: int, length: int) -> tuple[nn.Module, int]:
    """A max-pool of size ``pool`` or, where the series is already shorter than ``pool``, none.

    Short series are handled by construction: the pool is dropped where the series is
    shorter than it.
    :return: the module and the length after it.
    """
    if pool > 1 and length >= pool:
        return nn.MaxPool1d(pool), length // pool
    return nn.Identity(), length
