"""Starts a real bedtwin-server on an ephemeral port for end-to-end tests."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(os.environ["BEDTWIN_BIN"])  # folder with bedtwin and bedtwin-server
SOURCE = Path(os.environ["BEDTWIN_SOURCE"])
sys.path.insert(0, str(SOURCE / "clients" / "python"))

from bedtwin_client import Client, RpcError, TransportError  # noqa: E402,F401


def load_program(name: str) -> dict:
    return json.loads((SOURCE / "tests" / "data" / "programs" / name).read_text())


class Server:
    """A bedtwin-server process with its own data folder."""

    def __init__(self, data: Path | None = None, *extra: str, threads: int = 2):
        self.data = Path(data) if data else Path(tempfile.mkdtemp(prefix="bedtwin-e2e-"))
        self.extra = list(extra)
        self.threads = threads
        self.proc: subprocess.Popen | None = None
        self.port = 0

    def start(self) -> "Server":
        info = self.data / "server.json"
        if info.exists():
            info.unlink()
        if getattr(self, "log", None):
            self.log.close()
        self.log = open(self.data / "server.log", "ab")
        self.proc = subprocess.Popen(
            [str(BIN / "bedtwin-server"), "--data", str(self.data), "--listen", "127.0.0.1:0", "--http", "127.0.0.1:0",
             "--files-root", str(SOURCE), "--threads", str(self.threads), *self.extra],
            stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 30
        while not info.exists():
            if self.proc.poll() is not None:
                raise RuntimeError(f"bedtwin-server exited with {self.proc.returncode}: "
                                   + (self.data / "server.log").read_text()[-2000:])
            if time.monotonic() > deadline:
                raise RuntimeError("bedtwin-server did not start within 30 s")
            time.sleep(0.02)
        self.info = json.loads(info.read_text())
        self.port = self.info["port"]
        self.http_port = self.info.get("http_port")
        return self

    @property
    def address(self) -> str:
        return f"127.0.0.1:{self.port}"

    def client(self, **kw) -> Client:
        return Client(self.address, **kw)

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 90) -> int:
        assert self.proc
        self.proc.send_signal(sig)
        rc = self.proc.wait(timeout=timeout)
        self.log.close()
        self.log = None
        return rc

    def cli(self, *args: str, check: bool = False) -> subprocess.CompletedProcess:
        return subprocess.run([str(BIN / "bedtwin"), *args, "--server", self.address], capture_output=True,
                              text=True, check=check, timeout=600)
