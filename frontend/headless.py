"""How this project drives headless Chromium (end-to-end tests and the studio benchmark).

Debian's Chromium (installed by ``make browser``), never a browser downloaded by
Playwright. The flags keep it off the closed network (background networking, component
updates, sync) and give it software WebGL (SwiftShader) for the 3-D canvas.
"""

CHROMIUM = "/usr/bin/chromium"
"""Debian's Chromium binary."""
CHROMIUM_ARGS = [
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
"""Launch flags that work on this machine kind (as root, no GPU, no outside network)."""

PIXEL_PROBE_JS = r"""
(() => {
  // Installed before the page's own scripts (Playwright add_init_script).
  const probe = (window.__probe = { keys: [], frames: [], recv: [], sent: [] });
  // Keep every WebGL frame readable after it is composited, so a frame can be sampled.
  const getContext = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function (type, attrs) {
    if (type === "webgl" || type === "webgl2") {
      attrs = Object.assign({}, attrs || {}, { preserveDrawingBuffer: true });
    }
    return getContext.call(this, type, attrs);
  };
  const epoch = () => performance.timeOrigin + performance.now();
  const onKey = (e) => probe.keys.push([performance.timeOrigin + e.timeStamp, e.key]);
  window.addEventListener("keydown", onKey, true);
  // Websocket traffic (arrival time and bytes), to split where a step's time goes.
  const WS = window.WebSocket;
  class ProbedWS extends WS {
    constructor(...args) {
      super(...args);
      this.addEventListener("message", (ev) => {
        const d = ev.data;
        probe.recv.push([epoch(), d.byteLength ?? d.size ?? d.length ?? 0]);
      });
    }
    send(data) {
      probe.sent.push([epoch(), data.byteLength ?? data.size ?? data.length ?? 0]);
      return super.send(data);
    }
  }
  window.WebSocket = ProbedWS;
  // Sample the 3-D canvas once per animation frame (a 96 x 60 downscale); record every
  // frame whose sample differs from the frame before.
  const W = 96, H = 60;
  const small = document.createElement("canvas");
  small.width = W; small.height = H;
  const ctx = small.getContext("2d", { willReadFrequently: true });
  let last = null;
  function tick() {
    let big = null;
    for (const c of document.querySelectorAll("canvas")) {
      if (!big || c.width * c.height > big.width * big.height) big = c;
    }
    if (big && big.width > 0) {
      ctx.drawImage(big, 0, 0, W, H);
      const d = ctx.getImageData(0, 0, W, H).data;
      if (last) {
        let n = 0;
        for (let i = 0; i < d.length; i += 4) {
          const dd = Math.abs(d[i] - last[i]) + Math.abs(d[i + 1] - last[i + 1]);
          if (dd + Math.abs(d[i + 2] - last[i + 2]) > 30) n++;
        }
        if (n > 0) probe.frames.push([epoch(), n]);
      }
      last = d;
    }
    requestAnimationFrame(tick);
  }
  requestAnimationFrame(tick);
})();
"""
"""A probe for key-press-to-pixels timing, added to a page before its scripts run.

It records in ``window.__probe`` (all times in epoch milliseconds, the same clock as
Python's ``time.time()`` on this machine): ``keys`` (each keydown, as the browser stamped
it), ``recv`` / ``sent`` (every websocket message and its bytes) and ``frames`` (each
animation frame whose 96 × 60 downscale of the 3-D canvas differs from the frame before,
with the number of changed sample pixels). The WebGL context is created with
``preserveDrawingBuffer`` so a frame can be read after it is drawn; the sample is taken in
a ``requestAnimationFrame`` callback, so a change is stamped at most one frame late.
"""
