"""A picture of the 2-D pad: the four corner genomes and where the pad stands between them."""

from __future__ import annotations


def pad_figure(u: float, v: float):
    """Plotly figure of the unit square with corners A (0,0), B (1,0), C (0,1), D (1,1) and
    a marker at ``(u, v)``; each edge is a great-circle arc between its two corners."""
    import plotly.graph_objects as go

    corners = {"A": (0, 0), "B": (1, 0), "C": (0, 1), "D": (1, 1)}
    fig = go.Figure()
    fig.add_trace(
        go.Scatter(
            x=[0, 1, 1, 0, 0],
            y=[0, 0, 1, 1, 0],
            mode="lines",
            line={"color": "#9aa5b5", "width": 1},
            hoverinfo="skip",
        )
    )
    fig.add_trace(
        go.Scatter(
            x=[p[0] for p in corners.values()],
            y=[p[1] for p in corners.values()],
            mode="markers+text",
            text=list(corners),
            textposition=["bottom left", "bottom right", "top left", "top right"],
            marker={"size": 9, "color": "#6b7f99"},
            hoverinfo="skip",
        )
    )
    fig.add_trace(
        go.Scatter(
            x=[u],
            y=[v],
            mode="markers",
            marker={"size": 13, "color": "#e8590c", "symbol": "diamond"},
            hovertemplate="u %{x:.2f}, v %{y:.2f}<extra></extra>",
        )
    )
    axis = {
        "range": [-0.25, 1.25],
        "showgrid": False,
        "zeroline": False,
        "showticklabels": False,
        "fixedrange": True,
    }
    fig.update_layout(
        showlegend=False,
        margin={"l": 4, "r": 4, "t": 4, "b": 4},
        xaxis=axis,
        yaxis=axis | {"scaleanchor": "x"},
        plot_bgcolor="#ffffff",
        paper_bgcolor="#ffffff",
    )
    return fig
