"""Transformer encoder over time with a convolutional front end (the paper's Transformer)."""

from __future__ import annotations

import optuna
import torch
from torch import nn

from classifiers.models.base import SeriesModel, SinePositions, dense_head, pad_to_windows

#: Attention heads of every encoder layer: divides every d_model of Table 1 (16-256).
N_HEADS = 4
#: Table 1's embedding widths, 2^4 to 2^8.
D_MODELS = [16, 32, 64, 128, 256]


def encoder(d_model: int, n_layers: int, dropout: float) -> nn.TransformerEncoder:
    """``n_layers`` pre-norm encoder layers of width ``d_model`` (feed-forward 4 x d_model)."""
    if d_model < N_HEADS or d_model % N_HEADS:
        raise ValueError(f"d_model must be a multiple of {N_HEADS}, got {d_model}")
    if n_layers < 1:
        raise ValueError(f"need at least one encoder layer, got {n_layers}")
    layer = nn.TransformerEncoderLayer(
        d_model,
        N_HEADS,
        dim_feedforward=4 * d_model,
        dropout=dropout,
        batch_first=True,
        norm_first=True,
    )
    return nn.TransformerEncoder(layer, n_layers, enable_nested_tensor=False)


class Transformer(SeriesModel):
    """A strided convolution turns windows of ``kernel`` steps, every ``kernel // 2`` steps
    (half-overlapping), into ``d_model``-wide tokens; sine positions are added, an encoder
    attends over all tokens, and their mean goes to one dense layer of 64.

    The stride shortens the sequence the encoder attends over (200 steps give 49 tokens with
    kernel 8, 24 with 16), which keeps attention cheap enough to score every control step.
    The series is padded by repeating its last step so that the windows cover it (one window
    at least), so any length >= 1 works.

    :param n_encoder: encoder layers (Table 1: 1-8).
    :param kernel: front-end kernel size ({8, 16}).
    :param d_model: embedding width (2^4-2^8).
    :param dropout: dropout in the encoder and the head ([0, 0.5)).
    :param n_units: neurons of the one hidden dense layer (64).
    """

    def __init__(
        self, n_channels: int, length: int, n_classes: int = 3,
        n_encoder: int = 2, kernel: int = 8, d_model: int = 32, dropout: float = 0.1, n_units: int = 64,
    ) -> None:  # fmt: skip
        super().__init__(n_channels, length, n_classes)
        if kernel < 1:
            raise ValueError(f"Transformer kernel must be >= 1, got {kernel}")
        self.kernel, self.stride = kernel, max(1, kernel // 2)
        self.embed = nn.Conv1d(n_channels, d_model, kernel, stride=self.stride)
        self.positions = SinePositions(d_model)
        self.encoder = encoder(d_model, n_encoder, dropout)
        self.head = dense_head(d_model, 1, n_units, dropout, n_classes)

    def forward(self, x: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        self.check_input(x, fixed_length=False)
        h = self.embed(pad_to_windows(x.transpose(1, 2), self.kernel, self.stride)).transpose(1, 2)
        h = self.positions(h)
        return self.head(self.encoder(h).mean(dim=1))


def search_space(trial: optuna.Trial) -> dict:
    """Table 1: 1-8 encoder layers, kernel {8, 16}, d_model 2^4-2^8, head 1 x 64, dropout."""
    return {
        "n_encoder": trial.suggest_int("n_encoder", 1, 8),
        "kernel": trial.suggest_categorical("kernel", [8, 16]),
        "d_model": trial.suggest_categorical("d_model", D_MODELS),
        "dropout": trial.suggest_float("dropout", 0.0, 0.5),
    }
