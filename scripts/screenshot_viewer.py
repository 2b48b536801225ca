"""Screenshot of a real recording in Rerun's web viewer, taken with headless Chromium (for the README).

    python scripts/screenshot_viewer.py                      # records a physics episode, writes docs/images/…
    python scripts/screenshot_viewer.py --rrd run.rrd --out shot.png

It starts the web viewer (bound to 127.0.0.1) and Chromium itself, drives Chromium over the DevTools protocol (a
minimal stdlib websocket client below), waits for the viewer to render, saves ``Page.captureScreenshot``, and
stops both processes by PID. Needs ``chromium`` on PATH (``apt-get install -y chromium``).
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from urllib.parse import urlparse

from imagine_phys.viz import viewer

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "docs" / "images" / "viewer_physics_grow.png"
#: The README's recording: ``imagine-phys record --env physics --goal "Grow any plant" --policy expert --episodes 2
#: --seed 3``.
RECORDING = {"backend": "physics", "goal": "Grow any plant", "policy": "expert", "episodes": 2, "seed": 3}


class WebSocket:
    """Just enough of RFC 6455 for the DevTools protocol: masked text frames out, (fragmented) frames in."""

    def __init__(self, url: str, timeout: float = 60.0) -> None:
        parts = urlparse(url)
        self.sock = socket.create_connection((parts.hostname, parts.port), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        request = (
            f"GET {parts.path} HTTP/1.1\r\nHost: {parts.hostname}:{parts.port}\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
        )
        self.sock.sendall(request.encode())
        response = b""
        while b"\r\n\r\n" not in response:
            response += self.sock.recv(4096)
        head, self._pending = response.split(b"\r\n\r\n", 1)
        if b" 101 " not in head.split(b"\r\n", 1)[0]:
            raise ConnectionError(f"websocket handshake failed: {head[:200]!r}")

    def _read(self, n: int) -> bytes:
        while len(self._pending) < n:
            chunk = self.sock.recv(1 << 20)
            if not chunk:
                raise ConnectionError("websocket closed")
            self._pending += chunk
        data, self._pending = self._pending[:n], self._pending[n:]
        return data

    def send(self, text: str) -> None:
        payload = text.encode()
        header = bytes([0x81])
        n = len(payload)
        if n < 126:
            header += bytes([0x80 | n])
        elif n < 1 << 16:
            header += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            header += bytes([0x80 | 127]) + struct.pack(">Q", n)
        mask = os.urandom(4)
        self.sock.sendall(header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))

    def recv(self) -> str:
        message = b""
        while True:
            first, second = self._read(2)
            n = second & 0x7F
            if n == 126:
                n = struct.unpack(">H", self._read(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", self._read(8))[0]
            payload = self._read(n)
            opcode = first & 0x0F
            if opcode == 0x8:
                raise ConnectionError("websocket closed by peer")
            if opcode in (0x9, 0xA):  # ping / pong: DevTools does not need answers here
                continue
            message += payload
            if first & 0x80:
                return message.decode()

    def close(self) -> None:
        self.sock.close()


class DevTools:
    """Calls DevTools methods on one page and waits for their results."""

    def __init__(self, ws: WebSocket) -> None:
        self.ws, self.next_id = ws, 0

    def call(self, method: str, **params: object) -> dict:
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            reply = json.loads(self.ws.recv())
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})


def page_websocket(port: int, timeout: float = 30.0) -> str:
    """The DevTools websocket of Chromium's first page."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=2) as resp:
                pages = [t for t in json.load(resp) if t.get("type") == "page"]
            if pages:
                return pages[0]["webSocketDebuggerUrl"]
        except OSError:
            pass
        time.sleep(0.25)
    raise TimeoutError("Chromium's DevTools endpoint did not come up")


def start_chromium(port: int, profile: str, width: int, height: int) -> subprocess.Popen:
    """Headless Chromium with software WebGL (no GPU here), DevTools on loopback."""
    binary = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if binary is None:
        raise FileNotFoundError("no chromium on PATH (apt-get install -y chromium)")
    args = [
        binary, "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
        f"--remote-debugging-port={port}", "--remote-debugging-address=127.0.0.1", f"--user-data-dir={profile}",
        f"--window-size={width},{height}", "--hide-scrollbars", "--no-first-run", "--no-default-browser-check",
        "about:blank",
    ]
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)


def stop_chromium(proc: subprocess.Popen) -> None:
    """SIGTERM Chromium by PID; if it lingers, SIGKILL its own process group (its renderers)."""
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def record(path: Path) -> None:
    """Record the README's episodes (``RECORDING``) to ``path``."""
    from imagine_phys.viz.recording import record_episodes

    record_episodes(RECORDING["backend"], RECORDING["goal"], RECORDING["policy"], path, episodes=RECORDING["episodes"],
                    seed=RECORDING["seed"])


def screenshot(rrd: Path, out: Path, *, wait: float, width: int, height: int) -> None:
    """Serve ``rrd`` on the web viewer, open it in Chromium, save a PNG to ``out``; stops both by PID."""
    web_port, grpc_port, cdp_port = viewer.free_port(), viewer.free_port(), viewer.free_port()
    plan = viewer.plan_view([rrd], web=True, web_port=web_port, grpc_port=grpc_port)
    server = viewer.start(plan)
    chromium = None
    try:
        if not viewer.wait_until_serving(server, [web_port, grpc_port]):
            raise RuntimeError(f"the web viewer did not start (pid {server.pid}, exit {server.poll()})")
        with tempfile.TemporaryDirectory(prefix="imagine-phys-chromium-") as profile:
            chromium = start_chromium(cdp_port, profile, width, height)
            try:
                ws = WebSocket(page_websocket(cdp_port))
                tools = DevTools(ws)
                tools.call("Page.enable")
                tools.call("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1,
                           mobile=False)
                tools.call("Emulation.setEmulatedMedia",  # the viewer's dark theme, as the native viewer shows it
                           features=[{"name": "prefers-color-scheme", "value": "dark"}])
                tools.call("Page.navigate", url=plan.url)
                time.sleep(wait)
                shot = tools.call("Page.captureScreenshot", format="png")
                ws.close()
            finally:
                stop_chromium(chromium)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(base64.b64decode(shot["data"]))
    finally:
        viewer.stop(server)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rrd", type=Path, help="recording to show (default: record the README's episodes)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--wait", type=float, default=15.0, help="seconds to let the viewer load and render")
    parser.add_argument("--width", type=int, default=1600)
    parser.add_argument("--height", type=int, default=900)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="imagine-phys-shot-") as tmp:
        rrd = args.rrd
        if rrd is None:
            rrd = Path(tmp) / "readme.rrd"
            record(rrd)
        screenshot(rrd, args.out, wait=args.wait, width=args.width, height=args.height)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
