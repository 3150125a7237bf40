"""The decoder: shapes, causality, and KV-cache decoding equal to full recomputation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from backend.design import sample_designs
from backend.genome import GrammarBatch, design_to_tokens, get_config
from backend.genome._decoder import Decoder
from backend.genome._model import generate
from backend.genome._tokens import BOS, MAX_LEN, PAD, VOCAB_SIZE


@pytest.fixture(scope="module")
def decoder():
    torch.manual_seed(0)
    return Decoder(get_config("tiny").decoder, latent_dim=32).eval()


def test_forward_shape_and_causality(decoder):
    z = torch.randn(3, 32)
    tok = torch.randint(5, 40, (3, 20))
    out = decoder(z, tok)
    assert out.shape == (3, 20, VOCAB_SIZE)
    # Changing a later token leaves earlier logits untouched; changing z changes them.
    tok2 = tok.clone()
    tok2[:, 12] = 4
    out2 = decoder(z, tok2)
    assert torch.allclose(out[:, :12], out2[:, :12], atol=1e-6)
    assert not torch.allclose(out[:, 12:], out2[:, 12:])
    assert not torch.allclose(decoder(torch.randn(3, 32), tok)[:, 0], out[:, 0])
    with pytest.raises(ValueError, match="longer than"):
        decoder(z, torch.zeros(1, MAX_LEN + 1, dtype=torch.long))


def test_cached_steps_equal_full_forward(decoder):
    d = next(iter(sample_designs(1, seed=4)))
    tok = torch.from_numpy(design_to_tokens(d))[None].repeat(2, 1)
    z = torch.randn(2, 32)
    full = decoder(z, tok)
    with torch.inference_mode():
        cache = decoder.start(z)
        steps = torch.stack([decoder.step(cache, tok[:, t]) for t in range(tok.shape[1])], 1)
    assert cache.length == tok.shape[1]
    torch.testing.assert_close(steps, full, atol=2e-5, rtol=1e-4)


def _greedy_full_recompute(decoder, z, geometric):
    """Reference decoder: recompute the whole prefix at every step, no cache."""
    g = GrammarBatch(z.shape[0], geometric=geometric)
    while not g.finished:
        prefix = torch.from_numpy(g.tokens[:, : g.position])
        with torch.inference_mode():
            logits = decoder(z, prefix)[:, -1]
        allowed = torch.from_numpy(g.allowed())
        pick = logits.masked_fill(~allowed, float("-inf")).argmax(-1).numpy()
        pick[g.done] = PAD
        g.step(pick)
    return g.tokens


@pytest.mark.parametrize("geometric", [False, True])
def test_kv_cache_greedy_decode_equals_full_recompute(decoder, geometric):
    z = torch.randn(4, 32, generator=torch.Generator().manual_seed(3))
    fast = generate(decoder, z, geometric=geometric)
    slow = _greedy_full_recompute(decoder, z, geometric)
    np.testing.assert_array_equal(fast, slow)
    assert (fast[:, 0] == BOS).all()


def test_sampled_decode_is_seeded(decoder):
    z = torch.randn(3, 32, generator=torch.Generator().manual_seed(9))
    a = generate(decoder, z, geometric=False, greedy=False, generator=torch.Generator().manual_seed(1))
    b = generate(decoder, z, geometric=False, greedy=False, generator=torch.Generator().manual_seed(1))
    np.testing.assert_array_equal(a, b)
