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
