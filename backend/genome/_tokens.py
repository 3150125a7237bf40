"""Design ⇄ token sequence: the genome's vocabulary, layout and per-position metadata.

Layout of one sequence (positions counted from 0)::

    BOS | 39 root tokens | (control, 12 segment tokens) × n_segments | EOS | PAD ...

- Root tokens: the hub's 4 parameters in ``HUB_PARAMS`` order, then spokes 0..4, each
  with its 7 parameters in ``SPOKE_PARAMS`` order.
- Each segment starts with a control token: ``NEW_APPENDAGE`` for the first segment of
  an appendage, ``EXTEND`` for the others; then its 12 parameters in ``SEGMENT_PARAMS``
  order. Appendages follow each other in the design's order (built-spoke index order).
- A value token for bin ``b`` is ``VALUE_OFFSET + b``; which parameter it writes is implied
  by its position, so one value range ``0..127`` serves every parameter (the largest bin
  count is 128). Bins are the parameter table's uniform bins; decoding takes bin centres.
- Activation: bin 1 iff the spoke is *built* (``Design.built_spokes``: activation > 0, or
  the single largest when none is), else bin 0; decoding gives +0.5 / -0.5. So a design
  whose activations are all ≤ 0 still tokenizes with exactly one active spoke.
- Hinge axis: bin 0 ``lateral``, bin 1 ``normal`` (``HINGE_AXES`` order).

Vocabulary 133 = 5 specials + 128 value tokens, and at most 366 positions
= BOS + 39 + 25 × 13 + EOS. The paper's decoder table states 137 tokens and 368 positions
but the paper does not list its special symbols: 137 - 128 = 9 and 368 - 366 = 2 point to
four more specials and two more positions (e.g. markers closing the root and the body).
We keep only the symbols the grammar needs: the root's end is implied by position 40 and
an appendage's end by the next NEW_APPENDAGE or EOS, so no marker carries information.

Because every segment takes exactly 13 positions, the *position alone* fixes what is due
there: :data:`POSITION_BINS` and :data:`POSITION_IS_CONTROL` tabulate it for the model and
the grammar (a control position also admits EOS once the design is complete).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from backend.design import (
    HINGE_AXES,
    HUB_PARAMS,
    MAX_SEGMENTS,
    N_ROOT_PARAMS,
    N_SEGMENT_PARAMS,
    N_SPOKES,
    SEGMENT_PARAMS,
    SPOKE_PARAMS,
    Design,
    DesignError,
    Hub,
    ParamSpec,
    Segment,
    Spoke,
    root_param_specs,
)

PAD = 0
"""Padding after EOS (and the only token a finished sequence admits)."""
BOS = 1
"""Start of sequence (position 0)."""
EOS = 2
"""End of sequence: only at a control position, once the design is complete."""
NEW_APPENDAGE = 3
"""Control token: the next 12 tokens are the first segment of a new appendage."""
EXTEND = 4
"""Control token: the next 12 tokens add a segment to the current appendage."""
VALUE_OFFSET = 5
"""Token of bin ``b`` is ``VALUE_OFFSET + b``."""
MAX_BINS = 128
"""Largest bin count of any parameter (spoke azimuth)."""
VOCAB_SIZE = VALUE_OFFSET + MAX_BINS
"""133 tokens: 5 specials and 128 value tokens."""
SEGMENT_STRIDE = 1 + N_SEGMENT_PARAMS
"""13 positions per segment: its control token and its 12 values."""
ROOT_START = 1
"""Position of the first root token."""
SEGMENTS_START = ROOT_START + N_ROOT_PARAMS
"""Position 40: the first segment's control token."""
MAX_LEN = SEGMENTS_START + MAX_SEGMENTS * SEGMENT_STRIDE + 1
"""366 positions: BOS, 39 root tokens, 25 segments of 13, EOS."""

assert VOCAB_SIZE == 133 and MAX_LEN == 366
assert max(s.bins for s in (*HUB_PARAMS, *SPOKE_PARAMS, *SEGMENT_PARAMS)) == MAX_BINS

_ROOT_SPECS: tuple[ParamSpec, ...] = tuple(root_param_specs())
_ACT_INDEX = next(i for i, s in enumerate(SPOKE_PARAMS) if s.name == "activation")
_HINGE_INDEX = next(i for i, s in enumerate(SEGMENT_PARAMS) if s.name == "hinge_axis")
ACTIVATION_POSITIONS: tuple[int, ...] = tuple(
    ROOT_START + len(HUB_PARAMS) + i * len(SPOKE_PARAMS) + _ACT_INDEX for i in range(N_SPOKES)
)
"""The five positions holding the spokes' activation tokens (6, 13, 20, 27, 34)."""


def _position_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[ParamSpec | None, ...]]:
    bins = np.zeros(MAX_LEN, dtype=np.int64)
    is_control = np.zeros(MAX_LEN, dtype=bool)
    param_index = np.full(MAX_LEN, -1, dtype=np.int64)
    specs: list[ParamSpec | None] = [None] * MAX_LEN
    for i, spec in enumerate(_ROOT_SPECS):
        bins[ROOT_START + i] = spec.bins
        param_index[ROOT_START + i] = i
        specs[ROOT_START + i] = spec
    for k in range(MAX_SEGMENTS):
        start = SEGMENTS_START + k * SEGMENT_STRIDE
        is_control[start] = True
        for j, spec in enumerate(SEGMENT_PARAMS):
            bins[start + 1 + j] = spec.bins
            param_index[start + 1 + j] = j
            specs[start + 1 + j] = spec
    # The last position admits only EOS (after a 25th segment): a control position.
    is_control[MAX_LEN - 1] = True
    for a in (bins, is_control, param_index):
        a.setflags(write=False)
    return bins, is_control, param_index, tuple(specs)


POSITION_BINS, POSITION_IS_CONTROL, POSITION_PARAM_INDEX, POSITION_SPECS = _position_tables()
"""Per-position metadata over ``MAX_LEN`` positions (read-only arrays):

- ``POSITION_BINS`` (366,) int64: bin count of the parameter due there, 0 at BOS and at
  control positions.
- ``POSITION_IS_CONTROL`` (366,) bool: positions 40 + 13k (k = 0..25), where a control
  token or EOS is due.
- ``POSITION_PARAM_INDEX`` (366,) int64: index into ``root_param_specs()`` (positions
  1..39) or into ``SEGMENT_PARAMS`` (segment positions); -1 elsewhere.
- ``POSITION_SPECS``: the ``ParamSpec`` due at each position, ``None`` at BOS/controls.
"""


class TokenError(DesignError):
    """A token sequence that is not a design; the message names the offending position."""


def _value_arrays() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-position low, span (high - low) and 'written as its bin directly' flags."""
    low, span = np.zeros(MAX_LEN), np.ones(MAX_LEN)
    direct = np.zeros(MAX_LEN, dtype=bool)
    for p, spec in enumerate(POSITION_SPECS):
        if spec is not None:
            low[p], span[p] = spec.low, spec.high - spec.low
            direct[p] = spec.kind != "continuous"
    return low, span, direct


_POS_LOW, _POS_SPAN, _POS_DIRECT = _value_arrays()


def design_to_tokens(design: Design) -> np.ndarray:
    """The token sequence of ``design``: BOS, root, segments, EOS.

    Returns int64 array of shape (T,), T = 41 + 13 × n_segments (≤ ``MAX_LEN``), no padding.
    Bins are ``ParamSpec.bin_of``'s, computed for the whole sequence at once.
    """
    built = set(design.built_spokes)
    # Values in token order; activation and hinge axis are written as their bin directly,
    # controls and BOS/EOS get placeholders overwritten below.
    vals: list[float] = [0.0]
    vals.extend(getattr(design.hub, s.name) for s in HUB_PARAMS)
    for i, spoke in enumerate(design.spokes):
        vals.extend(
            (1.0 if i in built else 0.0) if s.kind == "binary" else getattr(spoke, s.name)
            for s in SPOKE_PARAMS
        )
    controls: list[int] = []
    for chain in design.appendages:
        for k, seg in enumerate(chain):
            controls.append(NEW_APPENDAGE if k == 0 else EXTEND)
            vals.append(0.0)
            vals.extend(
                float(HINGE_AXES.index(seg.hinge_axis)) if s.kind == "categorical" else getattr(seg, s.name)
                for s in SEGMENT_PARAMS
            )
    vals.append(0.0)
    T = len(vals)
    v = np.asarray(vals, dtype=np.float64)
    bins = POSITION_BINS[:T]
    # The formula of ParamSpec.bin_of, elementwise (same operations, same rounding).
    frac = (v - _POS_LOW[:T]) / _POS_SPAN[:T]
    b = np.clip(np.floor(frac * bins), 0, np.maximum(bins - 1, 0))
    b = np.where(_POS_DIRECT[:T], v, b)
    out = (VALUE_OFFSET + b).astype(np.int64)
    out[0] = BOS
    out[SEGMENTS_START : T - 1 : SEGMENT_STRIDE] = controls
    out[T - 1] = EOS
    return out


def _decode_value(spec: ParamSpec, token: int, position: int) -> float | str:
    b = token - VALUE_OFFSET
    if not 0 <= b < spec.bins:
        raise TokenError(
            f"position {position}: token {token} is not a bin of {spec.name} "
            f"(expected {VALUE_OFFSET}..{VALUE_OFFSET + spec.bins - 1})"
        )
    if spec.kind == "categorical":
        return HINGE_AXES[b]
    if spec.kind == "binary":
        return 0.5 if b == 1 else -0.5
    return float(spec.bin_centre(b))


def tokens_to_design(tokens: Sequence[int] | np.ndarray) -> Design:
    """Decode a token sequence (BOS .. EOS, optionally followed by PAD) into a design.

    Every value is its bin's centre. Raises :class:`TokenError` (a ``DesignError``) naming
    the first offending position for any sequence the grammar would not produce.
    """
    t = np.asarray(tokens)
    if t.size == 0:
        t = t.astype(np.int64)  # an empty list arrives as float64
    if t.ndim != 1 or not np.issubdtype(t.dtype, np.integer):
        raise TokenError(f"tokens: expected a 1-D integer sequence, got shape {t.shape} dtype {t.dtype}")
    seq = [int(x) for x in t]
    if not seq or seq[0] != BOS:
        raise TokenError(f"position 0: expected BOS ({BOS}), got {seq[0] if seq else 'nothing'}")
    if len(seq) < SEGMENTS_START:
        raise TokenError(f"position {len(seq)}: sequence ends inside the root (needs {N_ROOT_PARAMS} tokens)")
    # Values are float or str by each spec's kind: typed Any, the dataclasses check each field.
    root: list[Any] = [
        _decode_value(s, seq[ROOT_START + i], ROOT_START + i) for i, s in enumerate(_ROOT_SPECS)
    ]
    hub = Hub(**{s.name: root[i] for i, s in enumerate(HUB_PARAMS)})
    n_hub = len(HUB_PARAMS)
    spokes = tuple(
        Spoke(**{s.name: root[n_hub + i * len(SPOKE_PARAMS) + j] for j, s in enumerate(SPOKE_PARAMS)})
        for i in range(N_SPOKES)
    )
    n_active = sum(1 for p in ACTIVATION_POSITIONS if seq[p] == VALUE_OFFSET + 1)
    if n_active == 0:
        raise TokenError(f"position {ACTIVATION_POSITIONS[-1]}: no spoke is active (all activations bin 0)")

    chains: list[list[Segment]] = []
    pos = SEGMENTS_START
    while True:
        if pos >= len(seq):
            raise TokenError(f"position {pos}: sequence ends without EOS")
        tok = seq[pos]
        if tok == EOS:
            if len(chains) < n_active:
                raise TokenError(
                    f"position {pos}: EOS after {len(chains)} appendage(s), {n_active} active spoke(s) need "
                    f"{n_active}"
                )
            break
        n_seg = sum(len(c) for c in chains)
        if n_seg >= MAX_SEGMENTS:
            raise TokenError(f"position {pos}: expected EOS after {MAX_SEGMENTS} segments, got {tok}")
        if tok == NEW_APPENDAGE:
            if len(chains) >= n_active:
                raise TokenError(
                    f"position {pos}: NEW_APPENDAGE would start appendage {len(chains) + 1} but only "
                    f"{n_active} spoke(s) are active"
                )
            chains.append([])
        elif tok == EXTEND:
            if not chains:
                raise TokenError(f"position {pos}: EXTEND before any NEW_APPENDAGE")
        else:
            raise TokenError(
                f"position {pos}: expected a control token (NEW_APPENDAGE, EXTEND) or EOS, got {tok}"
            )
        if pos + SEGMENT_STRIDE > len(seq):
            raise TokenError(f"position {len(seq)}: sequence ends inside a segment")
        values: dict[str, Any] = {
            s.name: _decode_value(s, seq[pos + 1 + j], pos + 1 + j) for j, s in enumerate(SEGMENT_PARAMS)
        }
        chains[-1].append(Segment(**values))
        pos += SEGMENT_STRIDE
    tail = seq[pos + 1 :]
    bad = next((i for i, x in enumerate(tail) if x != PAD), None)
    if bad is not None:
        raise TokenError(f"position {pos + 1 + bad}: only PAD may follow EOS, got {tail[bad]}")
    return Design(hub=hub, spokes=spokes, appendages=tuple(tuple(c) for c in chains))


def pad_batch(sequences: Sequence[np.ndarray], *, length: int | None = None) -> np.ndarray:
    """Stack token sequences into a PAD-filled int64 array of shape (B, length).

    ``length`` defaults to the longest sequence; a sequence longer than it raises ValueError.
    """
    n = max((len(s) for s in sequences), default=0) if length is None else length
    out = np.full((len(sequences), n), PAD, dtype=np.int64)
    for i, s in enumerate(sequences):
        if len(s) > n:
            raise ValueError(f"sequence {i} has {len(s)} tokens, longer than length {n}")
        out[i, : len(s)] = s
    return out


def designs_to_tokens(designs: Sequence[Design], *, length: int = MAX_LEN) -> np.ndarray:
    """Tokenize and pad a batch of designs: int64 (B, length), PAD after each EOS."""
    return pad_batch([design_to_tokens(d) for d in designs], length=length)
