"""One module per stage, each with ``register(subparsers)``."""
