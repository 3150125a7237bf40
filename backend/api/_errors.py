"""Validation errors as one line naming the field and the problem."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any


def _loc(loc: Sequence[Any]) -> str:
    parts = [str(p) for p in loc if p != "body"]
    out = ""
    for p in parts:
        out += f"[{p}]" if p.isdigit() else (f".{p}" if out else p)
    return out


def one_line(err: Mapping[str, Any]) -> str:
    """One pydantic error as ``field: problem``."""
    kind, loc, msg = err.get("type", ""), tuple(err.get("loc", ())), str(err.get("msg", ""))
    if kind == "json_invalid":
        return f"request body is not valid JSON: {err.get('ctx', {}).get('error', msg)}"
    if kind == "missing" and loc == ("body",):
        return "request body is missing (expected a JSON object)"
    msg = msg.removeprefix("Value error, ")
    where = _loc(loc)
    if kind == "extra_forbidden":
        return f"{where}: unknown field"
    if where and msg.startswith(f"{where} "):
        return msg  # the message names its field already ("z must have 32 numbers, …")
    return f"{where}: {msg}" if where else msg
