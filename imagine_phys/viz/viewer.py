"""Opening recordings: the native Rerun viewer where a display exists, else the web viewer served on loopback.

``imagine-phys view`` is :func:`plan_view` then :func:`start` (native) or :func:`serve` (web); this module
holds all of it except the flags and what is printed.

The viewer is the ``rerun`` binary shipped in the rerun-sdk wheel. It is started directly (not through the
``python -m rerun`` wrapper, which would add a parent process), so the PID returned is the server's own and
:func:`stop` ends exactly it.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

#: Loopback only: the web viewer serves whatever it loaded to anyone who can reach the port.
HOST = "127.0.0.1"
WEB_PORT = 9090
GRPC_PORT = 9876


class ViewerError(RuntimeError):
    """The viewer could not be started."""


def rerun_binary() -> str:
    """Path of the ``rerun`` executable bundled with rerun-sdk (``RERUN_CLI_PATH`` overrides it, as rerun does)."""
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return override
    import rerun_cli

    suffix = ".exe" if sys.platform.startswith("win") else ""
    path = Path(rerun_cli.__file__).with_name("rerun" + suffix)
    if not path.exists():
        raise FileNotFoundError(f"no rerun binary at {path}: is rerun-sdk installed?")
    return str(path)


def has_display(environ: dict[str, str] | None = None, platform: str = sys.platform) -> bool:
    """Whether a native window can open: macOS and Windows always; elsewhere ``DISPLAY`` or ``WAYLAND_DISPLAY``."""
    env = os.environ if environ is None else environ
    if platform == "darwin" or platform.startswith("win"):
        return True
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def web_url(web_port: int = WEB_PORT, grpc_port: int = GRPC_PORT, host: str = HOST) -> str:
    """The web viewer's address, pointing it at the gRPC proxy that serves the recording."""
    source = f"rerun+http://{host}:{grpc_port}/proxy"
    return f"http://{host}:{web_port}/?url={quote(source, safe='')}"


@dataclass(frozen=True)
class ViewPlan:
    """How a recording will be opened: the command line, and the URL when it is served on the web."""

    command: tuple[str, ...]
    url: str | None

    @property
    def web(self) -> bool:
        return self.url is not None


def plan_view(
    paths: Sequence[str | Path], *, web: bool | None = None, web_port: int = WEB_PORT, grpc_port: int = GRPC_PORT,
    host: str = HOST, memory_limit: str | None = None,
) -> ViewPlan:
    """The viewer command for ``paths``; ``web=None`` picks native when :func:`has_display`, else the web viewer."""
    files = [str(Path(p)) for p in paths]
    for f in files:
        if not Path(f).exists():
            raise FileNotFoundError(f"no recording at {f}")
    use_web = (not has_display()) if web is None else web
    command = [rerun_binary()]
    if memory_limit:
        command += ["--memory-limit", memory_limit]
    if not use_web:
        return ViewPlan(tuple(command + files), None)
    command += [
        "--bind", host, "--serve-web", "--web-viewer-port", str(web_port), "--port", str(grpc_port),
        "--hide-welcome-screen", *files,
    ]
    return ViewPlan(tuple(command), web_url(web_port, grpc_port, host))


def port_open(port: int, host: str = HOST) -> bool:
    """Whether something accepts TCP connections on ``host:port``."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.settimeout(0.2)
        return sock.connect_ex((host, port)) == 0


def free_port(host: str = HOST) -> int:
    """A TCP port nothing listens on right now (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def start(plan: ViewPlan, *, quiet: bool = True) -> subprocess.Popen[bytes]:
    """Start the viewer of ``plan``; returns the process (its ``pid`` is the viewer's)."""
    out = subprocess.DEVNULL if quiet else None
    return subprocess.Popen(list(plan.command), stdout=out, stderr=out, start_new_session=True)


def wait_until_serving(
    proc: subprocess.Popen[bytes], ports: Sequence[int], timeout: float = 30.0, host: str = HOST
) -> bool:
    """Wait until every port accepts connections; False if the process exits or the timeout passes first."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            return False
        if all(port_open(p, host) for p in ports):
            return True
        time.sleep(0.1)
    return False


def stop(proc: subprocess.Popen[bytes], timeout: float = 5.0) -> int | None:
    """End the viewer by its PID: SIGTERM, then SIGKILL after ``timeout`` seconds; returns its exit status."""
    if proc.poll() is None:
        try:
            os.kill(proc.pid, signal.SIGTERM)
            return proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return proc.wait()


def busy_ports(ports: Sequence[int], host: str = HOST) -> list[int]:
    """The ports of ``ports`` that something already listens on (the viewer could not bind them)."""
    return [port for port in ports if port_open(port, host)]


def serve(
    plan: ViewPlan, ports: Sequence[int], on_serving: Callable[[subprocess.Popen[bytes]], None] | None = None,
    timeout: float = 30.0,
) -> int:
    """Run the web viewer of ``plan`` until it exits, Ctrl-C or SIGTERM, then stop it by its PID; returns its exit
    status (0 after Ctrl-C or SIGTERM). ``on_serving`` is called once every port accepts connections; a viewer
    that exits or does not serve within ``timeout`` seconds is a :class:`ViewerError`."""
    proc = start(plan)
    previous = signal.signal(signal.SIGTERM, _interrupt)  # a `kill` of this process stops the server too
    try:
        if not wait_until_serving(proc, ports, timeout):
            raise ViewerError(f"the web viewer did not start (exit status {proc.poll()})")
        if on_serving is not None:
            on_serving(proc)
        return proc.wait() or 0
    except KeyboardInterrupt:
        return 0
    finally:
        stop(proc)
        signal.signal(signal.SIGTERM, previous)


def _interrupt(signum: int, frame: object) -> None:
    """SIGTERM handler: unwind like Ctrl-C so the viewer server is stopped by its PID."""
    raise KeyboardInterrupt
