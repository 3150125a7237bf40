"""The decoder: a pre-norm transformer that predicts the next design token from z.

- z (B, 32) → one linear layer → 8 memory vectors (B, 8, d).
- token embedding (vocabulary 133) + learned position embedding (366 positions).
- Each layer: x += SelfAttn(LN(x)) (causal); x += CrossAttn(LN(x), memory); x += FF(LN(x))
  with a GELU feed-forward. Attention uses ``F.scaled_dot_product_attention`` (a stock
  ``nn.TransformerDecoderLayer`` measured slower under CPU bf16 autocast).
- A final LayerNorm and a linear head give logits over the vocabulary.

:meth:`Decoder.forward` runs whole sequences (training, teacher forcing);
:meth:`Decoder.step` runs one position with a key/value cache (generation). Both compute
the same function: ``tests/genome/test_decoder.py`` checks cached decoding against full
recomputation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import torch
import torch.nn.functional as F  # noqa: N812 (the torch convention)
from torch import nn

from backend.genome._config import DecoderConfig
from backend.genome._tokens import MAX_LEN, VOCAB_SIZE


@dataclass
class KVCache:
    """Per-layer self-attention keys/values (B, H, MAX_LEN, dh) and memory keys/values."""

    k: list[torch.Tensor]
    v: list[torch.Tensor]
    mem_k: list[torch.Tensor]
    mem_v: list[torch.Tensor]
    length: int = 0
    """Positions written so far."""


class DecoderLayer(nn.Module):
    """Pre-norm causal self-attention, attention to memory, GELU feed-forward."""

    def __init__(self, cfg: DecoderConfig) -> None:
        super().__init__()
        d, self.h = cfg.width, cfg.heads
        if d % self.h:
            raise ValueError(f"decoder width {d} is not divisible by {self.h} heads")
        self.dh = d // self.h
        self.ln1, self.ln2, self.ln3 = nn.LayerNorm(d), nn.LayerNorm(d), nn.LayerNorm(d)
        self.qkv = nn.Linear(d, 3 * d)
        self.proj = nn.Linear(d, d)
        self.q_mem = nn.Linear(d, d)
        self.kv_mem = nn.Linear(d, 2 * d)
        self.proj_mem = nn.Linear(d, d)
        self.ff = nn.Sequential(nn.Linear(d, cfg.ff), nn.GELU(), nn.Linear(cfg.ff, d))
        self.dropout = cfg.dropout

    def _heads(self, x: torch.Tensor) -> torch.Tensor:
        b, t, _ = x.shape
        return x.view(b, t, self.h, self.dh).transpose(1, 2)

    def _merge(self, x: torch.Tensor) -> torch.Tensor:
        b, _, t, _ = x.shape
        return x.transpose(1, 2).reshape(b, t, self.h * self.dh)

    def memory_kv(self, memory: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Memory (B, M, d) → keys, values (B, H, M, dh)."""
        k, v = self.kv_mem(memory).chunk(2, dim=-1)
        return self._heads(k), self._heads(v)

    def _cross_ff(self, x: torch.Tensor, mem_k: torch.Tensor, mem_v: torch.Tensor) -> torch.Tensor:
        p = self.dropout if self.training else 0.0
        q = self._heads(self.q_mem(self.ln2(x)))
        x = x + self.proj_mem(self._merge(F.scaled_dot_product_attention(q, mem_k, mem_v, dropout_p=p)))
        return x + self.ff(self.ln3(x))

    def forward(self, x: torch.Tensor, mem_k: torch.Tensor, mem_v: torch.Tensor) -> torch.Tensor:
        """Whole sequences: x (B, T, d) → (B, T, d), causal."""
        p = self.dropout if self.training else 0.0
        q, k, v = (self._heads(t) for t in self.qkv(self.ln1(x)).chunk(3, dim=-1))
        x = x + self.proj(self._merge(F.scaled_dot_product_attention(q, k, v, is_causal=True, dropout_p=p)))
        return self._cross_ff(x, mem_k, mem_v)

    def step(
        self, x: torch.Tensor, k_cache: torch.Tensor, v_cache: torch.Tensor, t: int, mem_k, mem_v
    ) -> torch.Tensor:
        """One position ``t``: x (B, 1, d); writes its key/value into the caches."""
        q, k, v = (self._heads(u) for u in self.qkv(self.ln1(x)).chunk(3, dim=-1))
        k_cache[:, :, t : t + 1] = k
        v_cache[:, :, t : t + 1] = v
        a = F.scaled_dot_product_attention(q, k_cache[:, :, : t + 1], v_cache[:, :, : t + 1])
        x = x + self.proj(self._merge(a))
        return self._cross_ff(x, mem_k, mem_v)


class Decoder(nn.Module):
    """z → next-token logits; teacher-forced :meth:`forward` and cached :meth:`step`."""

    def __init__(self, cfg: DecoderConfig, *, latent_dim: int) -> None:
        super().__init__()
        self.cfg = cfg
        d = cfg.width
        self.memory = nn.Linear(latent_dim, cfg.memory * d)
        self.tok = nn.Embedding(VOCAB_SIZE, d)
        self.pos = nn.Embedding(MAX_LEN, d)
        self.layers = nn.ModuleList(DecoderLayer(cfg) for _ in range(cfg.layers))
        self.ln = nn.LayerNorm(d)
        self.head = nn.Linear(d, VOCAB_SIZE)
        nn.init.normal_(self.pos.weight, std=0.02)
        nn.init.normal_(self.tok.weight, std=0.02)

    @property
    def blocks(self) -> Sequence[DecoderLayer]:
        """``layers`` typed as :class:`DecoderLayer` items (a ``ModuleList`` types them ``nn.Module``)."""
        return cast("Sequence[DecoderLayer]", self.layers)

    def _memory(self, z: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        mem = self.memory(z).view(z.shape[0], self.cfg.memory, self.cfg.width)
        return [layer.memory_kv(mem) for layer in self.blocks]

    def forward(self, z: torch.Tensor, tokens: torch.Tensor) -> torch.Tensor:
        """z (B, latent), tokens (B, T) int64 (inputs: BOS first) → logits (B, T, V)."""
        t = tokens.shape[1]
        if t > MAX_LEN:
            raise ValueError(f"sequence of {t} tokens is longer than {MAX_LEN}")
        x = self.tok(tokens) + self.pos.weight[:t]
        for layer, (mk, mv) in zip(self.layers, self._memory(z), strict=True):
            x = layer(x, mk, mv)
        return self.head(self.ln(x))

    def start(self, z: torch.Tensor) -> KVCache:
        """An empty cache for a batch of genomes z (B, latent)."""
        b, h = z.shape[0], self.cfg.heads
        dh = self.cfg.width // h
        dtype = self.tok.weight.dtype
        mem = self._memory(z)
        return KVCache(
            k=[torch.zeros(b, h, MAX_LEN, dh, dtype=dtype) for _ in self.layers],
            v=[torch.zeros(b, h, MAX_LEN, dh, dtype=dtype) for _ in self.layers],
            mem_k=[m[0] for m in mem],
            mem_v=[m[1] for m in mem],
        )

    def step(self, cache: KVCache, token: torch.Tensor) -> torch.Tensor:
        """Feed ``token`` (B,) at position ``cache.length``; → logits (B, V) of the next."""
        t = cache.length
        if t >= MAX_LEN:
            raise ValueError(f"cache is full ({MAX_LEN} positions)")
        x = (self.tok(token) + self.pos.weight[t]).unsqueeze(1)
        for i, layer in enumerate(self.blocks):
            x = layer.step(x, cache.k[i], cache.v[i], t, cache.mem_k[i], cache.mem_v[i])
        cache.length = t + 1
        return self.head(self.ln(x))[:, 0]

    def keep(self, cache: KVCache, rows: torch.Tensor) -> None:
        """Drop finished rows from the cache: keep only ``rows`` (indices)."""
        for lst in (cache.k, cache.v, cache.mem_k, cache.mem_v):
            for i, t in enumerate(lst):
                lst[i] = t[rows]
