"""A network between the two sides on one machine: a UDP relay that holds each datagram for a
latency (a fixed part and a uniform jitter) and loses a fraction, in both directions, so that
a live run on loopback meets what a real link does (reordering included, when the jitter
exceeds the interval between datagrams). Seeded: the same draws every run.

The master sends to the relay's slave-facing port and the slave to its master-facing port;
each side sees its peer's datagrams come from the address it was given, as without it.
"""

from __future__ import annotations

import heapq
import select
import socket
import threading
import time
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError


@dataclass(frozen=True)
class NetworkSpec:
    """One-way latency ``delay`` + U(0, ``jitter``) (s) and independent ``loss`` (fraction)."""

    delay: float = 0.0
    jitter: float = 0.0
    loss: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not (self.delay >= 0 and self.jitter >= 0):
            raise ConfigError(
                f"network delay and jitter must be >= 0 s, got {self.delay}, {self.jitter}"
            )
        if not 0 <= self.loss < 1:
            raise ConfigError(f"network loss must be in [0, 1), got {self.loss}")

    @classmethod
    def parse(cls, text: str, seed: int = 0) -> NetworkSpec:
        """From ``DELAY_MS[,JITTER_MS[,LOSS]]``, e.g. ``5,2,0.01``."""
        parts = text.split(",")
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise ConfigError(f"--network {text!r}: DELAY_MS[,JITTER_MS[,LOSS]], numbers") from None
        if not 1 <= len(values) <= 3:
            raise ConfigError(f"--network {text!r}: DELAY_MS[,JITTER_MS[,LOSS]]")
        values += [0.0] * (3 - len(values))
        return cls(values[0] * 1e-3, values[1] * 1e-3, values[2], seed)

    def as_dict(self) -> dict:
        return {
            "delay_s": self.delay,
            "jitter_s": self.jitter,
            "loss": self.loss,
            "seed": self.seed,
        }


class Relay:
    """Both directions of the emulated network, on a thread of its own (see the module
    docstring), between the sides' real addresses ``master`` and ``slave``. The slave is to
    send to ``ports[0]`` (the relay as the master) and the master to ``ports[1]``."""

    def __init__(
        self,
        spec: NetworkSpec,
        master: tuple[str, int],
        slave: tuple[str, int],
        host: str = "127.0.0.1",
    ) -> None:
        self.spec, self.master, self.slave = spec, master, slave
        self._rng = np.random.default_rng(spec.seed)
        # as_master: where the slave sends, posing as the master; as_slave likewise
        self.as_master = self._socket(host)
        self.as_slave = self._socket(host)
        self.ports = (self.as_master.getsockname()[1], self.as_slave.getsockname()[1])
        self.forwarded = self.lost = 0
        self._queue: list[tuple[int, int, socket.socket, tuple[str, int], bytes]] = []
        self._count = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="iiobs-relay", daemon=True)
        self._thread.start()

    @staticmethod
    def _socket(host: str) -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind((host, 0))
        s.setblocking(False)
        return s

    def _run(self) -> None:
        socks = [self.as_master, self.as_slave]
        while not self._stop.is_set():
            now = time.monotonic_ns()
            while self._queue and self._queue[0][0] <= now:
                _, _, out, where, data = heapq.heappop(self._queue)
                try:
                    out.sendto(data, where)
                    self.forwarded += 1
                except OSError:
                    pass
            wait = 0.005 if not self._queue else max(0.0, (self._queue[0][0] - now) * 1e-9)
            ready, _, _ = select.select(socks, [], [], min(wait, 0.005))
            for sock in ready:
                self._take(sock)

    def _take(self, sock: socket.socket) -> None:
        # what the slave sent goes to the master from the relay's slave address, and back
        out, where = (
            (self.as_slave, self.master) if sock is self.as_master else (self.as_master, self.slave)
        )
        while True:
            try:
                data, _ = sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                continue
            u_loss, u_jitter = self._rng.random(2)
            if u_loss < self.spec.loss:
                self.lost += 1
                continue
            due = time.monotonic_ns() + int((self.spec.delay + self.spec.jitter * u_jitter) * 1e9)
            self._count += 1
            heapq.heappush(self._queue, (due, self._count, out, where, data))

    def close(self) -> dict:
        """Stop; what it did."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.as_master.close()
        self.as_slave.close()
        return {**self.spec.as_dict(), "forwarded": self.forwarded, "lost": self.lost}
