"""The studio server without a browser: the token's rate limits and junk websocket messages."""

from __future__ import annotations

import asyncio
import logging
import time

import msgspec
import pytest
import viser
from viser import _messages

from backend.service import DesignService, ServiceConfig
from frontend.studio import Studio, StudioConfig
from frontend.studio._app import TokenGate


def test_token_gate_doubles_the_wait_per_tab_and_caps_the_whole_studio():
    config = StudioConfig(token="t", token_wait_s=1.0, token_max_wait_s=5.0, token_tries_per_minute=4)
    gate = TokenGate(config)
    assert gate.wait_s(1, 100.0) == 0.0
    assert gate.miss(1, 100.0) == 1.0
    assert gate.wait_s(1, 100.5) == pytest.approx(0.5)
    assert gate.miss(1, 101.0) == 2.0 and gate.miss(1, 103.0) == 4.0 and gate.miss(1, 107.0) == 5.0  # capped
    assert gate.wait_s(2, 107.0) == pytest.approx(53.0)  # 4 misses this minute: every tab waits
    assert gate.wait_s(2, 160.5) == 0.0  # the first miss is over a minute old
    gate.forget(1)
    assert gate.wait_s(1, 161.0) == 0.0


def _encode(m: _messages.Message) -> bytes:
    return msgspec.msgpack.encode(m.as_serializable_dict())


def test_junk_websocket_messages_are_dropped_without_a_traceback(capfd, caplog):
    import websockets

    studio = Studio(StudioConfig(port=0, token="secret"), service=DesignService(ServiceConfig(resolution=32)))
    proto = [f"viser-v{viser.__version__}"]
    url = f"ws://127.0.0.1:{studio.port}"
    camera = _messages.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0),
        position=(1.0, 1.0, 1.0),
        fov=1.0,
        near=0.01,
        far=100.0,
        image_height=100,
        image_width=100,
        look_at=(0.0, 0.0, 0.0),
        up_direction=(0.0, 0.0, 1.0),
    )

    async def run() -> None:
        async with websockets.connect(url, subprotocols=proto) as ws:
            await ws.send(b"\x00\x01 not msgpack")
            await asyncio.sleep(0.5)
        async with websockets.connect(url, subprotocols=proto) as ws:
            await ws.send(_encode(camera))  # what a real tab sends first: now it has the token form
            end = time.monotonic() + 10
            while not studio._gates and time.monotonic() < end:
                await asyncio.sleep(0.05)
            _, field, _ = studio._gates[max(studio._gates)]
            for m in (
                _messages.GuiUpdateMessage(field._impl.uuid, {"no_such_prop": 1}),
                _messages.GuiUpdateMessage("not-a-gui-element", {"value": "x"}),
            ):
                await ws.send(_encode(m))
            await ws.send(msgspec.msgpack.encode({"type": "NoSuchMessage"}))
            await asyncio.sleep(1.0)

    try:
        with caplog.at_level(logging.WARNING):
            asyncio.run(run())
        time.sleep(0.3)
        assert studio.sessions == {}  # junk gets no session
        assert studio.dropped_messages == 3  # bad bytes, a bad property, an unknown message type
        err = capfd.readouterr().err
        assert "Traceback" not in err and "Traceback" not in caplog.text
        assert caplog.text.count("cannot") >= 3
    finally:
        studio.stop()
