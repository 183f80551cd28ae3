"""Long short-term memory network (the paper's LSTM), with per-step recurrent scoring."""

from __future__ import annotations

import optuna
import torch
from torch import nn

from classifiers.models.base import SeriesModel, dense_head

LSTMState = tuple[torch.Tensor, torch.Tensor]


class LSTM(SeriesModel):
    """Stacked LSTM over time; the last valid step's hidden state goes to one dense layer.

    Table 1 gives the LSTM's head as "1 layer of 1 neuron"; with three classes we read it as
    the output layer alone (dropout, then one dense layer to the classes), no hidden layer.
    The recurrent width is not in Table 1: fixed, 64 by default.

    :param n_lstm: stacked LSTM layers (Table 1: 1-5).
    :param hidden: units per LSTM layer.
    :param dropout: dropout between LSTM layers and before the output layer ([0, 0.5)).
    """

    incremental = True

    def __init__(
        self, n_channels: int, length: int, n_classes: int = 3,
        n_lstm: int = 1, hidden: int = 64, dropout: float = 0.2,
    ) -> None:  # fmt: skip
        super().__init__(n_channels, length, n_classes)
        if n_lstm < 1 or hidden < 1:
            raise ValueError(f"LSTM needs n_lstm >= 1 and hidden >= 1, got {n_lstm}, {hidden}")
        self.lstm = nn.LSTM(
            n_channels, hidden, n_lstm, batch_first=True, dropout=dropout if n_lstm > 1 else 0.0
        )
        self.head = dense_head(hidden, 0, 0, dropout, n_classes)

    def forward(self, x: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
        self.check_input(x, fixed_length=False)
        out, _ = self.lstm(x)
        if lengths is None:
            last = out[:, -1]
        else:
            idx = (lengths.to(out.device).long().clamp(1, out.shape[1]) - 1).view(-1, 1, 1)
            last = out.gather(1, idx.expand(-1, 1, out.shape[2])).squeeze(1)
        return self.head(last)

    def step(
        self, x: torch.Tensor, state: LSTMState | None = None
    ) -> tuple[torch.Tensor, LSTMState]:
        """Advance by new steps ``x`` (batch, steps, channels) from ``state``; logits after the last.

        Equal to :meth:`forward` on the whole series seen so far, at the cost of the new steps only.
        """
        self.check_input(x, fixed_length=False)
        out, state = self.lstm(x, state)
        return self.head(out[:, -1]), state


def search_space(trial: optuna.Trial) -> dict:
    """Table 1: 1-5 LSTM layers, one output layer, dropout [0, 0.5); no L2."""
    return {
        "n_lstm": trial.suggest_int("n_lstm", 1, 5),
        "dropout": trial.suggest_float("dropout", 0.0, 0.5),
    }
