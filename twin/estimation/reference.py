"""The TST as mvts_transformer writes it: the reference eager PyTorch forward for timings.

:class:`twin.estimation.transformer.Model` is already tuned for speed (one fused QKV
projection, PyTorch's fused attention kernel). The issue's reference figure for "eager
PyTorch" (about 2.3-2.6 ms per window on these machines) is the model as Zerveas et al.
publish it: sequence-first tensors, ``nn.MultiheadAttention`` and batch norm applied through
permutes (gzerveas/mvts_transformer, ``TransformerBatchNormEncoderLayer`` and
``TSTransformerEncoderClassiregressor``). :class:`MvtsReferenceTST` is that forward, written
here with the trained model's weights copied in, so that ``twin bench latency`` can report
both eager figures from the same run. It is for measurement only; parity with the model is
tested.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F  # noqa: N812

from twin.estimation import transformer


class _MvtsEncoderLayer(nn.Module):
    """Post-norm layer, (S, B, d) in and out, batch norm through (B, d, S) permutes."""

    def __init__(self, layer: nn.Module) -> None:
        super().__init__()
        d = layer.attn.qkv.in_features
        self.self_attn = nn.MultiheadAttention(d, layer.attn.n_heads, dropout=0.0)
        with torch.no_grad():
            self.self_attn.in_proj_weight.copy_(layer.attn.qkv.weight)
            self.self_attn.in_proj_bias.copy_(layer.attn.qkv.bias)
            self.self_attn.out_proj.weight.copy_(layer.attn.out.weight)
            self.self_attn.out_proj.bias.copy_(layer.attn.out.bias)
        self.linear1 = layer.ffn.lin1
        self.linear2 = layer.ffn.lin2
        # mvts_transformer's batch-norm layer permutes; its layer-norm one (the standard
        # nn.TransformerEncoderLayer) normalises the last axis as it comes.
        self.batch_norm = not isinstance(layer.norm1, nn.LayerNorm)
        self.norm1 = layer.norm1.bn if self.batch_norm else layer.norm1
        self.norm2 = layer.norm2.bn if self.batch_norm else layer.norm2

    def _norm(self, norm: nn.Module, x: torch.Tensor) -> torch.Tensor:
        return norm(x.permute(1, 2, 0)).permute(2, 0, 1) if self.batch_norm else norm(x)

    def forward(self, src: torch.Tensor) -> torch.Tensor:
        src2 = self.self_attn(src, src, src, need_weights=False)[0]
        src = self._norm(self.norm1, src + src2)
        src2 = self.linear2(F.relu(self.linear1(src)))
        return self._norm(self.norm2, src + src2)


class MvtsReferenceTST(nn.Module):
    """mvts_transformer's forward of a trained :class:`transformer.Model` (eval only).

    Args:
        model: the trained model; its weights are shared or copied, never changed.
    """

    def __init__(self, model: transformer.Model) -> None:
        super().__init__()
        self.d_model = model.d_model
        self.embed = model.embed  # the model's embedding (linear or convolutional), (B, H, d)
        self.pos = model.pos
        self.layers = nn.ModuleList(_MvtsEncoderLayer(layer) for layer in model.layers)
        self.elbow_head = model.elbow_head
        self.wrist_head = model.wrist_head
        self.readout = model.cfg.readout
        self.eval()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, H, C) normalised counts -> (B, 6) normalised pose."""
        inp = self.embed(x).permute(1, 0, 2) * math.sqrt(self.d_model)  # mvts's (H, B, d)
        inp = inp + self.pos.unsqueeze(1)
        for layer in self.layers:
            inp = layer(inp)
        out = transformer.read_out(F.relu(inp).permute(1, 0, 2), self.readout)
        return torch.cat([self.elbow_head(out), self.wrist_head(out)], dim=1)
