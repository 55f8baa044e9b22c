"""The UDP protocol between the real-time catenary server and a pantograph rig
(:mod:`master.realtime.hil`, docs/realtime.md): the datagrams' layout and kinds, their
parsing, the count of rejected datagrams and its rate-limited log, one side's peer (what it
keeps of the other's values, bounded; which rig it serves) and the sockets."""

from __future__ import annotations

import logging
import select
import socket
import struct
import time
from typing import Any

import numpy as np

from master.errors import CaseError

log = logging.getLogger(__name__)

MAGIC = b"PCAT"
VERSION = 1
HELLO, READY, HEAD, FORCE, BYE, BUSY = 1, 2, 3, 4, 5, 6
#: rig -> server: magic, version, kind, step, value
TO_SERVER = struct.Struct("<4sHHqd")
#: server -> rig: magic, version, kind, step, value, value
TO_RIG = struct.Struct("<4sHHqdd")
#: the values kept are those of the step awaited and of the steps up to this many after it;
#: a value for a later step is rejected (``too_far_ahead``): what a side keeps is bounded
#: whatever it is sent
AHEAD = 1024
#: rejected datagrams logged one line each in a second; the rest of that second's are
#: counted and said in one line when it has passed
LOG_PER_S = 5
#: the datagrams read between two looks at the step awaited and the time left
BATCH = 64
#: a served rig that has sent nothing valid this long [s] (half the rig timeout where that is
#: shorter) has gone: another rig's HELLO then takes its place
GONE_S = 1.0
#: the refused rigs' addresses remembered, each logged once (those beyond: rate-limited)
REFUSED_KEPT = 64


def parse(data: bytes, layout: struct.Struct, kinds: tuple[int, ...]):
    """(kind, step, values...) of a valid datagram, else (why, what is wrong): ``why`` the
    reason's key in ``summary.json``'s ``rejected_why``."""
    if len(data) != layout.size:
        return "size", f"{len(data)} bytes, expected {layout.size}"
    magic, version, kind, *rest = layout.unpack(data)
    if magic != MAGIC:
        return "magic", f"magic {magic!r}, expected {MAGIC!r}"
    if version != VERSION:
        return "version", f"version {version}, expected {VERSION}"
    if kind not in kinds:
        return "kind", f"kind {kind}, expected one of {kinds}"
    if not all(np.isfinite(rest[1:])):
        return "not_finite", "a value that is not finite"
    return (kind, *rest)


class Rejects:
    """Rejected datagrams, counted by why; the first :data:`LOG_PER_S` of each second logged
    one line each, the rest of the second's counted and said in one line once it has passed
    (:meth:`tick`), so that a flood cannot fill the log nor hold the loop in it."""

    def __init__(self):
        self.why: dict[str, int] = {}
        self.total = 0
        self._since = -np.inf  # when the second began
        self._said = 0  # lines logged in it
        self._unsaid: dict[str, int] = {}

    def add(self, why: str, text: str, address, say: bool = True) -> None:
        self.total += 1
        self.why[why] = self.why.get(why, 0) + 1
        if not say:
            return
        self.tick()
        if self._said < LOG_PER_S:
            self._said += 1
            log.warning("rejected a datagram from %s:%s: %s", *address[:2], text)
        else:
            self._unsaid[why] = self._unsaid.get(why, 0) + 1

    def tick(self, end: bool = False) -> None:
        """A new second where the last has passed (or at the ``end``): the datagrams rejected
        in it and not logged, said in one line."""
        now = time.monotonic()
        if now - self._since < 1.0 and not end:
            return
        if self._unsaid:
            counts = ", ".join(f"{why} {n}" for why, n in sorted(self._unsaid.items()))
            log.warning(
                "rejected %d more datagrams in the %.1f s before (%s)",
                sum(self._unsaid.values()), now - self._since, counts,
            )  # fmt: skip
            self._unsaid = {}
        self._since, self._said = now, 0


class Peer:
    """A UDP socket and the other side's values by step, read without blocking the loop.
    Values are kept for the step awaited (``floor``) and the :data:`AHEAD` after it only. A
    server's peer (``serving``) takes datagrams from one rig: the first to say HELLO, or one
    saying HELLO once that rig has sent nothing valid for ``gone`` seconds (``timeout`` before
    its first value); another rig is refused (counted, logged once, its HELLO answered
    BUSY)."""

    def __init__(self, sock: socket.socket, layout: struct.Struct, kinds: tuple[int, ...],
                 serving: bool = False, gone: float = GONE_S, timeout: float = 10.0):  # fmt: skip
        self.sock, self.layout, self.kinds = sock, layout, kinds
        self.sock.setblocking(False)
        self.serving, self.gone, self.timeout = serving, gone, timeout
        self.values: dict[int, tuple] = {}
        self.floor = 0  # the step awaited: a value for an earlier one is past
        self.newest = -1  # the newest step a value came for
        self.kept_max = 0  # the most values kept at once
        self.address: Any = None  # the rig served (a server's) / the server (a rig's)
        self.rejects = Rejects()
        self.refused: set = set()
        self.late = 0
        self.last_valid = time.monotonic()
        self.at = 0  # the step this side is at (a server's BUSY says it)
        self.hello = False  # a rig said HELLO (and has not been answered READY yet)
        self._ready = b""  # the READY sent to the rig served, answered again to a repeat
        self._fresh = False  # no value from the rig since that READY
        self.ready: tuple | None = None  # the server's READY: (first step, 0, w0)
        self.busy: int | None = None  # the server's BUSY: it serves another rig
        self.bye = False

    def drain(self, limit: int = BATCH) -> bool:
        """Up to ``limit`` waiting datagrams read, each valid one taken; True where more may
        be waiting."""
        n = 0
        while n < limit:
            try:
                data, address = self.sock.recvfrom(64)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as err:  # an ICMP "port unreachable" from a rig that went away
                log.debug("receive: %s", err)
                break
            n += 1
            got = parse(data, self.layout, self.kinds)
            if isinstance(got[0], str):
                self.rejects.add(got[0], got[1], address)
            else:
                self._take(address, *got)
        self.rejects.tick()
        return n == limit

    def _take(self, address, kind: int, step: int, *values: float) -> None:
        now = time.monotonic()
        if self.serving and address != self.address:
            # a rig answered READY and starting its pantograph has the rig timeout to send
            # its first head; one that has sent heads is gone after ``gone`` s of silence
            silent = now - self.last_valid
            served = self.address is not None and silent <= (
                self.timeout if self._fresh else self.gone
            )
            if kind != HELLO or served:
                self._refuse(address, kind)
                return
            self.address = address  # the first rig, or one in place of a rig gone
            self._ready, self.hello = b"", True
        elif kind == HELLO:
            if self._ready and self._fresh:  # a repeat, READY crossed it: answered again
                self.sock.sendto(self._ready, address)
            else:  # the first, or a rig that has begun again
                self.hello = True
        elif kind in (HEAD, FORCE):
            if step < self.floor:
                self.rejects.add("past_step", f"step {step}, the step awaited is "
                                 f"{self.floor}", address)  # fmt: skip
                return
            if step >= self.floor + AHEAD:
                self.rejects.add("too_far_ahead", f"step {step}, more than {AHEAD} steps "
                                 f"after the step awaited ({self.floor})", address)  # fmt: skip
                return
            self.values[step] = values
            self.newest = max(self.newest, step)
            self.kept_max = max(self.kept_max, len(self.values))
            self._fresh = False
        elif kind == READY:  # the rig's first step: the first value awaited
            self.ready, self.floor = (step, *values), step
        elif kind == BUSY:
            self.busy = step
        elif kind == BYE:
            self.bye = True
        self.address = address
        self.last_valid = now

    def _refuse(self, address, kind: int) -> None:
        """A datagram from another rig than the one served: counted; logged once for each
        such rig; a HELLO answered BUSY."""
        if self.address is None:  # no rig yet: it must say HELLO first
            self.rejects.add("no_hello", f"kind {kind} before any HELLO", address)
            return
        if address in self.refused:
            self.rejects.add("another_rig", "", address, say=False)
        elif len(self.refused) < REFUSED_KEPT:
            self.refused.add(address)
            self.rejects.add("another_rig", "", address, say=False)
            log.warning(
                "refusing a second rig at %s:%s: serving the rig at %s:%s; its datagrams "
                "are counted (rejected_why another_rig in summary.json), not logged again",
                *address[:2], *self.address[:2],
            )  # fmt: skip
        else:
            self.rejects.add("another_rig", f"from another rig than the one served "
                             f"({self.address[0]}:{self.address[1]})", address)  # fmt: skip
        if kind == HELLO:
            self.sock.sendto(TO_RIG.pack(MAGIC, VERSION, BUSY, self.at, 0.0, 0.0), address)

    def begin(self, step: int, ready: bytes = b"") -> None:
        """A session from ``step``: the values kept forgotten, ``step`` the one awaited;
        ``ready``, the server's READY, sent to the rig served."""
        self.values.clear()
        self.floor, self.newest = step, step - 1
        self.hello = False
        if ready:
            self._ready, self._fresh = ready, True
            self.sock.sendto(ready, self.address)

    def wait_for(self, step: int, timeout: float):
        """The values of ``step``, waiting at most ``timeout`` s for them; None if late: not
        come by then, or not to come (a value for a later step has come; a rig begins again)."""
        if step - self.floor > len(self.values):
            self.values = {s: v for s, v in self.values.items() if s >= step}
        else:
            for s in range(self.floor, step):
                self.values.pop(s, None)
        self.floor = max(self.floor, step)
        deadline = time.monotonic() + timeout
        while True:
            more = self.drain()
            if step in self.values:
                return self.values.pop(step)
            left = deadline - time.monotonic()
            if left <= 0 or self.newest > step or self.hello:
                self.late += 1
                return None
            if not more:
                select.select([self.sock], [], [], left)

    def wait_hello(self, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not self.hello:
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            select.select([self.sock], [], [], left)
            self.drain()
        return True

    def network(self) -> dict:
        """``summary.json``'s counts of what was rejected (``rejected``, the total, and
        ``rejected_why``) and kept (``kept_max``), the rejects not yet logged said."""
        self.rejects.tick(end=True)
        return {"rejected": self.rejects.total,
                "rejected_why": dict(sorted(self.rejects.why.items())),
                "kept_max": self.kept_max}  # fmt: skip


def listen(host: str, port: int) -> socket.socket:
    """The server's UDP socket bound to ``host:port`` (port 0: any free one); CaseError where
    it cannot be (a port in use, a host that is not this machine's)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((host, port))
    except OSError as err:
        sock.close()
        raise CaseError(
            f"serve --host {host} --port {port}: cannot listen there ({err.strerror}); give "
            "another --port (0: any free one) or an IPv4 address of this machine as --host"
        ) from None
    return sock


def connect(server: tuple[str, int]) -> socket.socket:
    """The rig's UDP socket connected to ``server`` (host, port), the host resolved;
    CaseError where it cannot be (a host name that does not resolve)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.connect(server)
    except OSError as err:
        sock.close()
        raise CaseError(
            f"rig --server {server[0]}:{server[1]}: cannot reach {server[0]} ({err.strerror});"
            " give the server's host name or IPv4 address"
        ) from None
    return sock
