"""Temporal multi-channel vision transformer (the paper's ViT, after Godoy et al. 2022)."""

from __future__ import annotations

import optuna
import torch
import torch.nn.functional as F
from torch import nn

from classifiers.models.base import SeriesModel, SinePositions, dense_head, pad_to_windows
from classifiers.models.transformer import D_MODELS, encoder


class ViT(SeriesModel):
    """Non-overlapping temporal patches of all channels embedded by a convolution (kernel =
    stride = patch), max-pooled, then transformer blocks; the token mean goes to the head.

    The series is padded by repeating its last step to a whole number of patches (one at least),
    and a pool larger than the token count is dropped, so any length >= 1 works.

    :param kernel: patch length ({2, 3}).
    :param pool: token max-pool size ({2, 3}).
    :param d_model: token width (2^4-2^8).
    :param n_blocks: transformer blocks (Table 1: 5).
    :param n_layers: hidden dense layers of the head (1-4).
    :param n_units: neurons per dense layer (64).
    :param dropout: dropout in the blocks and the head ([0, 0.5)).
    """

    def __init__(
        self, n_channels: int, length: int, n_classes: int = 3,
        kernel: int = 2, pool: int = 2, d_model: int = 32, n_blocks: int = 5,
        n_layers: int = 1, n_units: int = 64, dropout: float = 0.1,
    ) -> None:  # fmt: skip
        super().__init__(n_channels, length, n_classes)
        if kernel < 1 or pool < 1:
            raise ValueError(f"ViT needs kernel >= 1 and pool >= 1, got {kernel}, {pool}")
        self.kernel = kernel
        self.patch = nn.Conv1d(n_channels, d_model, kernel, stride=kernel)
        self.pool_size = pool
        self.positions = SinePositions(d_model)
        self.blocks = encoder(d_model, n_blocks, dropout)
        self.head = dense_head(d_model, n_layers, n_units, dropout, n_classes)

    def forward(self, x: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        self.check_input(x, fixed_length=False)
        x = x.transpose(1, 2)
        tokens = self.patch(pad_to_windows(x, self.kernel, self.kernel))
        if self.pool_size > 1 and tokens.shape[2] >= self.pool_size:
            tokens = F.max_pool1d(tokens, self.pool_size)
        h = tokens.transpose(1, 2)
        h = self.positions(h)
        return self.head(self.blocks(h).mean(dim=1))


def search_space(trial: optuna.Trial) -> dict:
    """Table 1: 5 blocks, patch kernel {2, 3}, pool {2, 3}, d_model 2^4-2^8, head 1-4 x 64."""
    return {
        "kernel": trial.suggest_categorical("kernel", [2, 3]),
        "pool": trial.suggest_categorical("pool", [2, 3]),
        "d_model": trial.suggest_categorical("d_model", D_MODELS),
        "n_layers": trial.suggest_int("n_layers", 1, 4),
        "dropout": trial.suggest_float("dropout", 0.0, 0.5),
    }
