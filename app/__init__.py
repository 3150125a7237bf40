"""Entry points: the ``morpho`` CLI and the launcher that wires the studio together."""
