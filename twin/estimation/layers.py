"""Building blocks shared by the Transformer models: attention and the position-wise FFN.

Written out (fused QKV projection, explicit head split) rather than nn.MultiheadAttention,
so that the numpy fast path mirrors the module weight for weight.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F  # noqa: N812


class MultiHeadSelfAttention(nn.Module):
    """Self-attention with one fused (d, 3d) QKV projection.

    No dropout on the attention weights: the paper applies dropout after each attention
    and feed-forward sub-layer (the encoder layer does), and weight dropout would force
    torch onto its slow math kernel (a Bernoulli draw per score, ~40% of a training step).

    Args:
        d_model: model width.
        n_heads: heads; d_model must be divisible by it.
    """

    def __init__(self, d_model: int, n_heads: int) -> None:
        super().__init__()
        if d_model % n_heads:
            raise ValueError(f"d_model {d_model} is not divisible by n_heads {n_heads}")
        self.n_heads = n_heads
        self.qkv = nn.Linear(d_model, 3 * d_model)
        self.out = nn.Linear(d_model, d_model)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, S, d) -> (B, S, d)."""
        b, s, d = x.shape
        qkv = self.qkv(x).reshape(b, s, 3, self.n_heads, d // self.n_heads)
        q, k, v = qkv.permute(2, 0, 3, 1, 4).unbind(0)  # each (B, heads, S, dh)
        y = F.scaled_dot_product_attention(q, k, v)
        return self.out(y.transpose(1, 2).reshape(b, s, d))


class FeedForward(nn.Module):
    """Linear(d, d_ff) -> ReLU -> Dropout -> Linear(d_ff, d)."""

    def __init__(self, d_model: int, d_ff: int, dropout: float) -> None:
        super().__init__()
        self.lin1 = nn.Linear(d_model, d_ff)
        self.lin2 = nn.Linear(d_ff, d_model)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (..., d) -> (..., d)."""
        return self.lin2(self.drop(F.relu(self.lin1(x))))


class SequenceBatchNorm(nn.Module):
    """BatchNorm1d over the feature axis of (B, S, d) sequences, as mvts_transformer uses.

    Batch (not layer) normalisation is mvts_transformer's default for time series, where
    it copes better than LayerNorm with outlier values; in eval it is a fixed affine map.
    """

    def __init__(self, d_model: int) -> None:
        super().__init__()
        self.bn = nn.BatchNorm1d(d_model, eps=1e-5)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, S, d) -> (B, S, d)."""
        return self.bn(x.transpose(1, 2)).transpose(1, 2)


#: Normalisations an encoder layer offers (mvts_transformer's ``norm`` option).
NORMS = ("batch", "layer")


def sequence_norm(kind: str, d_model: int) -> nn.Module:
    """``batch``: :class:`SequenceBatchNorm`; ``layer``: LayerNorm over each step's features.

    Raises:
        ValueError: an unknown kind.
    """
    if kind == "batch":
        return SequenceBatchNorm(d_model)
    if kind == "layer":
        return nn.LayerNorm(d_model, eps=1e-5)
    raise ValueError(f"unknown norm {kind!r}; choose one of {NORMS}")


class EncoderLayer(nn.Module):
    """Post-norm encoder layer: x = N(x + Drop(MHA(x))); x = N(x + Drop(FFN(x))).

    Args:
        d_model, n_heads, d_ff, dropout: the layer's sizes and dropout.
        norm: ``batch`` (mvts_transformer's default) or ``layer``.
    """

    def __init__(
        self, d_model: int, n_heads: int, d_ff: int, dropout: float, norm: str = "batch"
    ) -> None:
        super().__init__()
        self.attn = MultiHeadSelfAttention(d_model, n_heads)
        self.ffn = FeedForward(d_model, d_ff, dropout)
        self.norm1 = sequence_norm(norm, d_model)
        self.norm2 = sequence_norm(norm, d_model)
        self.drop1 = nn.Dropout(dropout)
        self.drop2 = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, S, d) -> (B, S, d)."""
        x = self.norm1(x + self.drop1(self.attn(x)))
        return self.norm2(x + self.drop2(self.ffn(x)))


#: Where an MLP head drops features in training: after each hidden layer, or once, on
#: its input (as the CNN-LSTM drops its last state before its linear layer).
HEAD_DROPOUT_PLACES = ("hidden", "input")


def mlp_head(
    n_in: int, hidden: tuple[int, ...], n_out: int, dropout: float, dropout_at: str = "hidden"
) -> nn.Sequential:
    """Linear -> ReLU (-> Dropout) per hidden width, then a final Linear.

    Args:
        n_in: input features.
        hidden: hidden widths.
        n_out: outputs.
        dropout: the dropout rate.
        dropout_at: one of :data:`HEAD_DROPOUT_PLACES`: ``hidden`` drops after each hidden
            layer's ReLU, ``input`` once, before the first Linear.
    """
    if dropout_at not in HEAD_DROPOUT_PLACES:
        raise ValueError(
            f"unknown head dropout place {dropout_at!r}; choose one of {HEAD_DROPOUT_PLACES}"
        )
    layers: list[nn.Module] = [nn.Dropout(dropout)] if dropout_at == "input" else []
    for width in hidden:
        layers += [nn.Linear(n_in, width), nn.ReLU()]
        if dropout_at == "hidden":
            layers.append(nn.Dropout(dropout))
        n_in = width
    layers.append(nn.Linear(n_in, n_out))
    return nn.Sequential(*layers)
