"""Python client for bedtwin-server (JSON-RPC 2.0, one message per line; docs/protocol.md).

Standard library only::

    from bedtwin_client import Client
    with Client("127.0.0.1:7878") as c:
        job = c.submit(program)                # dict: the job
        job = c.wait(job["job_id"], on_progress=print)
        res = c.results(job["job_id"], series=["kinetic_translational"])
"""

from __future__ import annotations

import json
import os
import socket
import time
from collections import deque
from typing import Any, Callable, Iterable

__all__ = ["Client", "RpcError", "TransportError"]

PROTOCOL = "bedtwin-rpc"
VERSION = 1
FINAL_STATES = ("succeeded", "failed", "cancelled")


class TransportError(RuntimeError):
    """The server could not be reached or the connection broke."""


class RpcError(RuntimeError):
    """An error answer: code, message and data {reason, field, detail}."""

    def __init__(self, code: int, message: str, data: dict | None = None):
        super().__init__(f"{message} (code {code})")
        self.code = code
        self.message = message
        self.data = data or {}
        self.reason = self.data.get("reason", "")
        self.field = self.data.get("field", "")


class Client:
    def __init__(self, address: str | None = None, token: str | None = None,
                 client_name: str = "bedtwin-python", timeout: float = 600.0):
        address = address or os.environ.get("BEDTWIN_SERVER", "127.0.0.1:7878")
        host, _, port = address.rpartition(":")
        try:
            self._sock = socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout)
        except (OSError, ValueError) as e:
            raise TransportError(f"cannot connect to bedtwin-server at {address}: {e}") from e
        self._buf = b""
        self._id = 0
        self._notes: deque = deque()
        self.timeout = timeout
        params = {"client": client_name, "protocol": PROTOCOL, "version": VERSION}
        token = token or os.environ.get("BEDTWIN_TOKEN")
        if token:
            params["token"] = token
        self.hello = self.call("server.hello", **params)

    # -- transport -------------------------------------------------------------------
    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _read_line(self, timeout: float | None) -> str | None:
        deadline = None if timeout is None else time.monotonic() + timeout
        while b"\n" not in self._buf:
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                return None
            self._sock.settimeout(left)
            try:
                chunk = self._sock.recv(65536)
            except socket.timeout:
                return None
            except OSError as e:
                raise TransportError(f"connection lost: {e}") from e
            if not chunk:
                raise TransportError("the server closed the connection")
            self._buf += chunk
        line, _, self._buf = self._buf.partition(b"\n")
        return line.decode("utf-8", errors="replace").rstrip("\r")

    def call(self, method: str, **params: Any) -> Any:
        """One request; an error answer raises RpcError."""
        self._id += 1
        rid = self._id
        msg = {"jsonrpc": "2.0", "method": method, "params": params, "id": rid}
        try:
            self._sock.sendall((json.dumps(msg) + "\n").encode())
        except OSError as e:
            raise TransportError(f"connection lost: {e}") from e
        while True:
            line = self._read_line(self.timeout)
            if line is None:
                raise TransportError(f"no answer to {method} within {self.timeout} s")
            reply = json.loads(line)
            if "method" in reply and "id" not in reply:
                self._notes.append(reply)
                continue
            if "error" in reply and reply.get("id") in (rid, None):
                e = reply["error"]
                raise RpcError(e.get("code", 0), e.get("message", "error"), e.get("data"))
            if reply.get("id") == rid:
                return reply.get("result")

    def notification(self, timeout: float) -> dict | None:
        """The next notification ({"method", "params"}), or None after `timeout` seconds."""
        if self._notes:
            return self._notes.popleft()
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            line = self._read_line(left)
            if line is None:
                return None
            msg = json.loads(line)
            if "method" in msg:
                return msg

    # -- methods ---------------------------------------------------------------------
    def health(self) -> dict:
        return self.call("server.health")

    def validate(self, program: dict) -> dict:
        return self.call("program.validate", program=program)

    def submit(self, program: dict, idempotency_key: str | None = None, name: str | None = None) -> dict:
        params: dict = {"program": program}
        if idempotency_key:
            params["idempotency_key"] = idempotency_key
        if name:
            params["name"] = name
        return self.call("job.submit", **params)

    def job(self, job_id: int) -> dict:
        return self.call("job.get", job_id=job_id)

    def jobs(self, state: str | None = None, limit: int = 50) -> list[dict]:
        """All jobs (paging through job.list)."""
        out, after = [], 0
        while True:
            params: dict = {"after": after, "limit": limit}
            if state:
                params["state"] = state
            page = self.call("job.list", **params)
            out += page["jobs"]
            if page["next_after"] is None:
                return out
            after = page["next_after"]

    def cancel(self, job_id: int) -> dict:
        return self.call("job.cancel", job_id=job_id)

    def wait(self, job_id: int, on_progress: Callable[[dict], None] | None = None,
             timeout: float | None = None, interval_s: float = 0.5) -> dict:
        """Blocks until the job ends; returns the job. Progress notifications go to on_progress."""
        sub = self.call("job.subscribe", job_id=job_id, interval_s=interval_s)
        state = sub["job"]["state"]
        start = last_poll = time.monotonic()
        while state not in FINAL_STATES:
            if timeout is not None and time.monotonic() - start > timeout:
                raise TimeoutError(f"job {job_id} still {state} after {timeout} s")
            note = self.notification(1.0)
            if note and note["params"].get("job_id") == job_id:
                if note["method"] == "job.progress" and on_progress:
                    on_progress(note["params"])
                elif note["method"] == "job.state":
                    state = note["params"]["state"]
            if time.monotonic() - last_poll > 5.0:  # never hang on a dropped notification
                state = self.job(job_id)["state"]
                last_poll = time.monotonic()
        self.call("job.unsubscribe", job_id=job_id)
        return self.job(job_id)

    def import_log(self, folder: str) -> dict:
        """Sends a bench-log folder (log.json + data.csv) inline; returns the measurement."""
        from pathlib import Path
        d = Path(folder)
        return self.call("measurement.import", log_json=(d / "log.json").read_text(), data_csv=(d / "data.csv").read_text())

    def compare(self, measurement_id: int, program: dict | None = None, model: dict | None = None) -> dict:
        """Starts a comparison job of an imported log against the model; returns the job."""
        return self._analysis("compare.run", measurement_id, program, model)

    def diagnose(self, measurement_id: int, program: dict | None = None, model: dict | None = None) -> dict:
        """Starts a diagnosis job of an imported log; returns the job (wait, then results()["summary"])."""
        return self._analysis("diagnose.run", measurement_id, program, model)

    def _analysis(self, method: str, measurement_id: int, program: dict | None, model: dict | None) -> dict:
        params: dict = {"measurement_id": measurement_id}
        if program is not None:
            params["program"] = program
        if model is not None:
            params["model"] = model
        return self.call(method, **params)

    def results(self, job_id: int, series: Iterable[str] | str | None = None, t_from: float | None = None,
                t_to: float | None = None, max_points: int = 2000, summary: bool = True) -> dict:
        params: dict = {"job_id": job_id, "max_points": max_points, "summary": summary}
        if series is not None:
            params["series"] = series if isinstance(series, str) else list(series)
        if t_from is not None:
            params["from"] = t_from
        if t_to is not None:
            params["to"] = t_to
        return self.call("run.results", **params)
