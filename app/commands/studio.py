"""``morpho studio``: serve the browser design studio and its HTTP API."""

from __future__ import annotations

import argparse
import os

from app._args import add_store_option
from app._errors import CliError
from app.launcher import TOKEN_ENV, LaunchConfig, LaunchError, serve


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("studio", help="serve the design studio in the browser (and the HTTP API)")
    p.add_argument("--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8080, help="studio port (default 8080)")
    p.add_argument("--api-port", type=int, default=8000, help="HTTP API port (default 8000)")
    p.add_argument(
        "--token", default=None, help=f"access token, required off loopback (default ${TOKEN_ENV})"
    )
    p.add_argument(
        "--model", default=None, help="genome checkpoint to load (default: the shipped model in models/)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the studio's random genomes and samples")
    add_store_option(p)
    p.add_argument(
        "--no-worker",
        dest="worker",
        action="store_false",
        help="do not run queued jobs in this process (leave them to `morpho worker`)",
    )
    p.set_defaults(func=_studio)


def launch_config(args: argparse.Namespace) -> LaunchConfig:
    """The launch settings from parsed flags (the token falls back to ``$MORPHO_TOKEN``)."""
    return LaunchConfig(
        host=args.host,
        port=args.port,
        api_port=args.api_port,
        token=args.token or os.environ.get(TOKEN_ENV) or None,
        model=args.model,
        seed=args.seed,
        jobs=str(args.store) if args.store is not None else None,
        worker=args.worker,
    )


def _studio(args: argparse.Namespace) -> int:
    try:
        serve(launch_config(args))
    except LaunchError as exc:
        raise CliError(str(exc)) from None
    return 0
