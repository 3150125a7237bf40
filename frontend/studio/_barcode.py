"""The genome as the paper's double barcode: for each of the 32 dimensions, the upper row
shows the positive part and the lower row the negative part, darker for larger magnitude."""

from __future__ import annotations

import numpy as np

from backend.genome import LATENT_DIM


def barcode_rows(z: np.ndarray) -> np.ndarray:
    """(2, 32): row 0 ``max(z, 0)``, row 1 ``max(−z, 0)``."""
    z = np.asarray(z, dtype=np.float64).reshape(LATENT_DIM)
    return np.stack([np.maximum(z, 0.0), np.maximum(-z, 0.0)])


def barcode_figure(z: np.ndarray):
    """A plotly heatmap of :func:`barcode_rows`, white (0) to near-black at ``max |z|``.

    The colour scale is fixed at [0, 0.5] (a unit vector's entries are rarely larger)
    so that two barcodes side by side compare; larger entries saturate.
    """
    import plotly.graph_objects as go

    rows = barcode_rows(z)
    fig = go.Figure(
        go.Heatmap(
            z=rows,
            x=list(range(LATENT_DIM)),
            y=["+", "−"],
            zmin=0.0,
            zmax=0.5,
            colorscale=[[0.0, "#ffffff"], [0.5, "#6b7f99"], [1.0, "#0b1a2e"]],
            showscale=False,
            xgap=1,
            ygap=2,
            hovertemplate="dim %{x} %{y}: %{z:.3f}<extra></extra>",
        )
    )
    fig.update_layout(
        margin={"l": 22, "r": 4, "t": 4, "b": 20},
        xaxis={"showgrid": False, "zeroline": False, "tickfont": {"size": 9}, "dtick": 4, "fixedrange": True},
        yaxis={
            "showgrid": False,
            "zeroline": False,
            "tickfont": {"size": 12},
            "autorange": "reversed",
            "fixedrange": True,
        },
        plot_bgcolor="#ffffff",
        paper_bgcolor="#ffffff",
    )
    return fig
