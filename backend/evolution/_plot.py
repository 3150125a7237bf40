"""Fitness curves as SVG (own writer) and PNG (Pillow, already installed with scikit-image).

matplotlib is not a dependency (pycma only warns without it), and plotly's image export
needs a browser; a curve is lines and bands on axes, which these two writers draw.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np

PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#17becf")
"""Series colours in order (colour-blind-safe enough for up to seven series)."""
_W, _H = 800, 420
_L, _R, _T, _B = 70, 270, 40, 50  # margins: the legend sits on the right


@dataclass(frozen=True)
class Series:
    """One curve: y over x, with an optional band (lo, hi) around it."""

    label: str
    x: np.ndarray
    y: np.ndarray
    lo: np.ndarray | None = None
    hi: np.ndarray | None = None


def _frame(series: list[Series]) -> tuple[float, float, float, float]:
    xs = np.concatenate([s.x for s in series])
    ys = np.concatenate(
        [
            np.concatenate([s.y, s.lo if s.lo is not None else s.y, s.hi if s.hi is not None else s.y])
            for s in series
        ]
    )
    x0, x1 = float(xs.min()), float(xs.max())
    y0, y1 = float(ys.min()), float(ys.max())
    if x1 == x0:
        x1 = x0 + 1
    pad = (y1 - y0) * 0.05 or 1.0
    return x0, x1, y0 - pad, y1 + pad


def _ticks(lo: float, hi: float, n: int = 5, *, integer: bool = False) -> np.ndarray:
    step = 10 ** np.floor(np.log10((hi - lo) / n))
    if integer:
        step = max(step, 1.0)
    for m in (1, 2, 5, 10):
        if (hi - lo) / (m * step) <= n:
            step *= m
            break
    return np.arange(np.ceil(lo / step) * step, hi + step * 1e-9, step)


def _integer_x(series: list[Series]) -> bool:
    return all(np.allclose(s.x, np.round(s.x)) for s in series)


def _mapper(frame):
    x0, x1, y0, y1 = frame

    def px(x):
        return _L + (np.asarray(x, dtype=float) - x0) / (x1 - x0) * (_W - _L - _R)

    def py(y):
        return _T + (y1 - np.asarray(y, dtype=float)) / (y1 - y0) * (_H - _T - _B)

    return px, py


def curve_svg(series: list[Series], *, title: str, xlabel: str, ylabel: str) -> str:
    """The curves as an SVG document (text)."""
    frame = _frame(series)
    px, py = _mapper(frame)
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{_W}" height="{_H}" viewBox="0 0 {_W} {_H}" '
        'font-family="sans-serif" font-size="12">',
        f'<rect width="{_W}" height="{_H}" fill="white"/>',
        f'<text x="{_W / 2}" y="22" text-anchor="middle" font-size="14">{escape(title)}</text>',
    ]
    for t in _ticks(frame[2], frame[3]):
        y = py(t)
        out.append(f'<line x1="{_L}" x2="{_W - _R}" y1="{y:.1f}" y2="{y:.1f}" stroke="#ddd"/>')
        out.append(f'<text x="{_L - 6}" y="{y + 4:.1f}" text-anchor="end">{t:g}</text>')
    for t in _ticks(frame[0], frame[1], integer=_integer_x(series)):
        x = px(t)
        out.append(f'<text x="{x:.1f}" y="{_H - _B + 16}" text-anchor="middle">{t:g}</text>')
    out.append(
        f'<rect x="{_L}" y="{_T}" width="{_W - _L - _R}" height="{_H - _T - _B}" fill="none" stroke="#333"/>'
    )
    out.append(f'<text x="{(_L + _W - _R) / 2}" y="{_H - 12}" text-anchor="middle">{escape(xlabel)}</text>')
    out.append(
        f'<text x="16" y="{(_T + _H - _B) / 2}" text-anchor="middle" '
        f'transform="rotate(-90 16 {(_T + _H - _B) / 2})">{escape(ylabel)}</text>'
    )
    for k, s in enumerate(series):
        c = PALETTE[k % len(PALETTE)]
        if s.lo is not None and s.hi is not None:
            pts = list(zip(px(s.x), py(s.hi), strict=True)) + list(
                zip(px(s.x[::-1]), py(s.lo[::-1]), strict=True)
            )
            poly = " ".join(f"{a:.1f},{b:.1f}" for a, b in pts)
            out.append(f'<polygon points="{poly}" fill="{c}" fill-opacity="0.15"/>')
        line = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(px(s.x), py(s.y), strict=True))
        out.append(f'<polyline points="{line}" fill="none" stroke="{c}" stroke-width="2"/>')
        ly = _T + 14 + 18 * k
        x_key = _W - _R + 12
        out.append(
            f'<line x1="{x_key}" x2="{x_key + 20}" y1="{ly - 4}" y2="{ly - 4}" '
            f'stroke="{c}" stroke-width="2"/>'
        )
        out.append(f'<text x="{_W - _R + 38}" y="{ly}">{escape(s.label)}</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"


def curve_png(series: list[Series], path: str | Path, *, title: str, xlabel: str, ylabel: str) -> Path:
    """The same curves as a PNG file (Pillow)."""
    from PIL import Image, ImageDraw

    frame = _frame(series)
    px, py = _mapper(frame)
    img = Image.new("RGB", (_W, _H), "white")
    band = Image.new("RGBA", (_W, _H), (0, 0, 0, 0))
    d, db = ImageDraw.Draw(img), ImageDraw.Draw(band)
    d.text((_W / 2, 14), title, fill="black", anchor="mm")
    for t in _ticks(frame[2], frame[3]):
        y = float(py(t))
        d.line([(_L, y), (_W - _R, y)], fill="#dddddd")
        d.text((_L - 6, y), f"{t:g}", fill="black", anchor="rm")
    for t in _ticks(frame[0], frame[1], integer=_integer_x(series)):
        d.text((float(px(t)), _H - _B + 12), f"{t:g}", fill="black", anchor="mm")
    d.text(((_L + _W - _R) / 2, _H - 14), xlabel, fill="black", anchor="mm")
    d.text((6, _T - 14), ylabel, fill="black", anchor="lm")
    for k, s in enumerate(series):
        c = PALETTE[k % len(PALETTE)]
        rgb = tuple(int(c[i : i + 2], 16) for i in (1, 3, 5))
        if s.lo is not None and s.hi is not None:
            pts = list(zip(px(s.x), py(s.hi), strict=True)) + list(
                zip(px(s.x[::-1]), py(s.lo[::-1]), strict=True)
            )
            db.polygon([(float(a), float(b)) for a, b in pts], fill=(*rgb, 40))
    img.paste(band, (0, 0), band)
    d = ImageDraw.Draw(img)
    d.rectangle([_L, _T, _W - _R, _H - _B], outline="#333333")
    for k, s in enumerate(series):
        c = PALETTE[k % len(PALETTE)]
        d.line([(float(a), float(b)) for a, b in zip(px(s.x), py(s.y), strict=True)], fill=c, width=2)
        ly = _T + 10 + 18 * k
        d.line([(_W - _R + 12, ly), (_W - _R + 32, ly)], fill=c, width=2)
        d.text((_W - _R + 38, ly), s.label, fill="black", anchor="lm")
    p = Path(path)
    img.save(p)
    return p
