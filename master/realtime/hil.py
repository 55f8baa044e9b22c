"""The catenary as a real-time server for a pantograph on a test rig (``python -m master serve``)
and an emulated rig (``python -m master rig``), over UDP.

The protocol (docs/realtime.md): datagrams of little-endian fields, each starting with the
magic ``b"PCAT"``, the version (uint16, 1) and the kind (uint16):

====== ========= ================================================= =====
kind   from      fields after the kind                             bytes
====== ========= ================================================= =====
HELLO  rig       int64 0, float64 0                                24
READY  server    int64 k0 (the first step), float64 0, float64 w0  32
HEAD   rig       int64 k, float64 head displacement w_k [m]        24
FORCE  server    int64 k, float64 F_k [N], float64 contact wire [m] 32
BYE    server    int64 n (the steps run), float64 0, float64 0     32
BUSY   server    int64 k (the server's step), float64 0, float64 0 32
====== ========= ================================================= =====

The exchange is the ``delayed`` coupling (:mod:`master.cosim.engine`): at step k the server
gives the catenary the head displacement the rig sent for step k - 1 (w_{-1} = w0, the contact
wire's height at the pantograph at t = 0, which READY tells the rig to start its head at) and
sends back F_k; the rig steps its pantograph with F_{k-1} (F_{-1} = 0). A datagram of another
size, magic, version or kind, for a step past or too far ahead (:data:`AHEAD`), or from another
rig than the one served is rejected (counted by why, logged at most a few lines a second) and
changes nothing; a rig joining a running server is answered READY at the server's step and
starts its pantograph there. Each side waits
for the other's value of step k - 1 at most ``wait`` seconds (default: half a step, so that the
network never holds the loop past its deadline), then holds the last valid value and counts the
step as late; a server whose rig has sent nothing valid for ``rig_timeout`` seconds stops, and
says so.
"""

from __future__ import annotations

import logging
import select
import socket
import struct
import time
from typing import Any

import numpy as np

from master.errors import CaseError, CoSimError
from master.options import option, positive
from master.run.folder import taken
from master.run.results import raise_stop, stopped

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


class _Rejects:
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


class _Peer:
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
        self.rejects = _Rejects()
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


def _in_folder(plan, sock: socket.socket, side, *options) -> dict:
    """``side(plan, sock, *options)`` (:func:`_serve`, :func:`_rig`) with the plan's folder
    taken as ``run`` takes it (:func:`master.run.folder.taken`: made, locked, an earlier
    run's files removed) and its ``case.toml`` written: after the socket, the last check;
    the socket closed after."""
    from master.case import write_case

    try:
        with taken(plan.out, plan.case.name, plan.force):
            write_case(plan.case, plan.out / "case.toml")
            return side(plan, sock, *options)
    finally:
        sock.close()


def serve(plan, sock: socket.socket, wait: float | None = None, rig_timeout: float = 10.0,
          ready=None, rig_starts=None) -> dict:  # fmt: skip
    """Run the planned case's catenary paced on the wall clock, serving a rig over UDP on
    the bound socket ``sock`` (:func:`listen`); ``plan`` from :func:`master.run.prepare` (the
    pantograph part unused). ``ready(address)`` is called once the folder is taken,
    ``rig_starts(address, step)`` each time a rig is answered READY. Writes
    ``timeseries.csv`` (time, contact force, the head displacement used, contact-wire
    displacement) and ``summary.json`` into the plan's folder and returns the summary; a
    server that fails or is interrupted (Ctrl-C) writes the rows it computed, then raises
    (:func:`master.run.results.raise_stop`)."""
    return _in_folder(plan, sock, _serve, wait, rig_timeout, ready, rig_starts)


def _serve(plan, sock, wait, rig_timeout, ready, rig_starts) -> dict:
    from master.cosim.unit import Unit
    from master.realtime.pace import Pacer, no_gc, pinned

    setup = plan.setup
    h, n = setup.step, plan.n_steps
    wait = 0.5 * h if wait is None else wait
    gone = min(GONE_S, rig_timeout / 2)
    peer = _Peer(sock, TO_SERVER, (HELLO, HEAD), serving=True, gone=gone, timeout=rig_timeout)
    if ready is not None:
        ready(sock.getsockname())
    cat = Unit.load("catenary", setup.catenary_fmu)
    rows = np.full((n + 1, 4), np.nan)
    status, error, k = "ok", None, 0
    pacer = Pacer(h, n)
    try:
        cat.begin(setup.t_end, setup.catenary_values)
        cat.call("fmi2ExitInitializationMode", cat.slave.exitInitializationMode, 0.0)
        vr_head, vr_force = cat.vr("head_displacement"), cat.vr("contact_force")
        vr_cwd = cat.vr("contact_wire_displacement")
        w0 = cat.slave.getReal([vr_cwd])[0]
        log.info("waiting for the rig's HELLO on %s:%d", *sock.getsockname()[:2])
        head = w0
        with no_gc(), pinned() as pacer.cpu:
            if not peer.wait_hello(rig_timeout):
                raise CoSimError(f"no rig said HELLO within {rig_timeout:g} s; stopping")
            pacer.start()
            for k in range(n + 1):
                t = k * h
                peer.at = k
                got = None
                if k == 1:  # the clock starts with the rig's first step: both in phase
                    got = peer.wait_for(0, rig_timeout)
                    if got is None and not peer.hello:
                        raise CoSimError(
                            f"the rig sent no head displacement within {rig_timeout:g} s of "
                            "READY; stopping"
                        )
                    pacer.due_now()
                if k < n:
                    pacer.wait(k)
                if k > 1:
                    got = peer.wait_for(k - 1, wait)
                if got is not None:
                    head = got[0]
                elif k > 0 and time.monotonic() - peer.last_valid > rig_timeout:
                    raise CoSimError(
                        f"the rig has sent nothing valid for {rig_timeout:g} s "
                        f"(step {k} of {n}); stopping"
                    )
                cat.slave.setReal([vr_head], [head])
                force, cwd = cat.slave.getReal([vr_force, vr_cwd])
                rows[k] = (t, force, head, cwd)
                if peer.hello:  # a rig (re)starting: it begins at this step, on the wire
                    head = cwd
                    peer.begin(k, TO_RIG.pack(MAGIC, VERSION, READY, k, 0.0, cwd))
                    if rig_starts is not None:
                        rig_starts(peer.address, k)
                sock.sendto(TO_RIG.pack(MAGIC, VERSION, FORCE, k, force, cwd), peer.address)
                if k == n:
                    break
                cat.call("fmi2DoStep", lambda t=t: cat.slave.doStep(t, h), t)
                pacer.done(k)
        sock.sendto(TO_RIG.pack(MAGIC, VERSION, BYE, n, 0.0, 0.0), peer.address)
    except (CoSimError, KeyboardInterrupt) as err:
        status, error = stopped(err)
    finally:
        cat.close(status == "ok")
    return _finish(
        plan, "server", status, error, rows, "contact_wire_displacement", pacer,
        {**peer.network(), "late_inputs": peer.late},
    )  # fmt: skip


def rig(plan, sock: socket.socket, wait: float | None = None,
        connect_timeout: float = 10.0) -> dict:  # fmt: skip
    """The planned case's pantograph, paced on the wall clock, coupled to a ``serve`` at the
    other end of the connected socket ``sock`` (:func:`connect`), from the step the server's
    READY names (a rig joining a running server starts its pantograph there): writes
    ``timeseries.csv`` (time, the force used, head displacement and velocity) and
    ``summary.json`` (round trips, late and lost answers) into the plan's folder and returns
    the summary; a rig that fails or is interrupted (Ctrl-C) writes the rows it computed,
    then raises."""
    return _in_folder(plan, sock, _rig, wait, connect_timeout)


def _join(peer: _Peer, server, timeout: float) -> tuple[int, float]:
    """HELLO every 0.2 s until the server's READY: (the first step, w0); CoSimError after
    ``timeout`` s without it (saying so where the server serves another rig)."""
    sock = peer.sock
    deadline = time.monotonic() + timeout
    while peer.ready is None:
        sock.send(TO_SERVER.pack(MAGIC, VERSION, HELLO, 0, 0.0))
        select.select([sock], [], [], 0.2)
        while peer.drain():
            pass
        if peer.ready is None and time.monotonic() > deadline:
            if peer.busy is not None:
                raise CoSimError(
                    f"the server {server[0]}:{server[1]} serves another rig and did not take "
                    f"this one within {timeout:g} s (it takes a rig once the one it serves has "
                    f"been silent for {GONE_S:g} s); stop the other rig first"
                )
            raise CoSimError(f"no answer from the server {server[0]}:{server[1]} within "
                             f"{timeout:g} s")  # fmt: skip
    k0, _, w0 = peer.ready
    return k0, w0


def _rig(plan, sock, wait, connect_timeout) -> dict:
    from master.cosim.unit import Unit
    from master.realtime.pace import Pacer, no_gc, percentiles, pinned

    setup = plan.setup
    h, n = setup.step, plan.n_steps
    wait = 0.5 * h if wait is None else wait
    server = sock.getpeername()
    peer = _Peer(sock, TO_RIG, (READY, FORCE, BYE, BUSY))
    pan = Unit.load("pantograph", setup.pantograph_fmu)
    rows = np.full((n + 1, 4), np.nan)
    sent = np.zeros(n + 1, np.int64)
    rtt: list[int] = []
    status, error = "ok", None
    pacer = Pacer(h, n)
    caught_up = 0
    try:
        with no_gc(), pinned(first=True) as pacer.cpu:
            k0, w0 = _join(peer, server, connect_timeout)
            t0 = k0 * h
            pan.begin(setup.t_end, setup.pantograph_values, start=t0)
            if setup.set_initial_head and setup.initial_head_parameter in pan.variables:
                pan.set_value(setup.initial_head_parameter, w0)
            pan.call("fmi2ExitInitializationMode", pan.slave.exitInitializationMode, t0)
            vr_head, vr_force = pan.vr(setup.head_name), pan.vr(setup.force_name)
            vrs_out = [vr_head]
            if setup.velocity_name and setup.velocity_name in pan.variables:
                vrs_out.append(pan.vr(setup.velocity_name))
            force = 0.0
            clock = time.perf_counter_ns
            pacer.start()
            for k in range(k0, n + 1):
                t = k * h
                if k < n:
                    if k > k0:
                        peer.drain()
                        if peer.newest > k:  # the server is a step ahead or more: catch up
                            pacer.due_now(k - k0)
                            caught_up += 1
                    pacer.wait(k - k0)
                values = pan.slave.getReal(vrs_out)
                sent[k] = clock()
                sock.send(TO_SERVER.pack(MAGIC, VERSION, HEAD, k, values[0]))
                if k > k0:
                    got = peer.wait_for(k - 1, wait)
                    if got is not None:
                        force = got[0]
                        if k - 2 >= k0:  # F_{k-1} is the server's answer to w_{k-2}
                            rtt.append(clock() - sent[k - 2])
                    elif peer.bye:  # the server has ended: no force will come
                        break
                rows[k] = (t, force, values[0], values[1] if len(values) > 1 else np.nan)
                if k == n:
                    break
                pan.slave.setReal([vr_force], [force])
                pan.call("fmi2DoStep", lambda t=t: pan.slave.doStep(t, h), t)
                pacer.done(k - k0)
    except (CoSimError, KeyboardInterrupt) as err:
        status, error = stopped(err)
    finally:
        pan.close(status == "ok")
    return _finish(
        plan, "rig", status, error, rows, "head_velocity", pacer,
        {
            "server": f"{server[0]}:{server[1]}",
            "late_answers": peer.late,
            **peer.network(),
            "caught_up": caught_up,
            "round_trip_us": percentiles(np.asarray(rtt, dtype=float) / 1e3),
        },
    )  # fmt: skip


def _finish(plan, role, status, error, rows, last_column, pacer, network) -> dict:
    """``timeseries.csv`` (the rows reached: time, contact force, head displacement and the
    side's ``last_column``) and ``summary.json`` of a server or rig, written whole; the summary,
    or after writing them, where the side failed or was interrupted, what
    :func:`master.run.results.raise_stop` raises."""
    from master.files import write_json

    out = plan.out
    done = rows[~np.isnan(rows[:, 0])]
    names = ["time", "contact_force", "head_displacement", last_column]
    tmp = out / "timeseries.csv.tmp"
    np.savetxt(tmp, done, fmt="%.17g", delimiter=",", header=",".join(names), comments="")
    tmp.replace(out / "timeseries.csv")
    summary = {
        "case": plan.case.name,
        "role": role,
        "status": status,
        "steps": plan.n_steps,
        "dt": plan.setup.step,
        "t_reached": float(done[-1, 0]) if len(done) else 0.0,
        "coupling": "delayed",
        "network": network,
        "realtime": pacer.summary(),
    }
    if error:
        summary["error"] = error
    write_json(out / "summary.json", summary)
    if status != "ok":
        raise_stop(status, error, f"what was computed is in {out / 'timeseries.csv'}")
    return summary


# --------------------------------------------------------------------------------------------
# The commands: python -m master serve / rig (master.cli's table names this module)
# --------------------------------------------------------------------------------------------
#: the longest --rig-timeout [s]
MAX_RIG_TIMEOUT_S = 86400.0
#: the longest --wait-us [us]
MAX_WAIT_US = 6e7


def _host_port(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host:
        raise ValueError(text)
    return host, int(port)


#: serve --port, rig --server, --rig-timeout, --wait-us
PORT = option(int, lambda p: 0 <= p <= 65535, "a port 0-65535 (0: any free one, printed)")
SERVER = option(
    _host_port, lambda a: 0 < a[1] <= 65535, "HOST:PORT, a port 1-65535, e.g. 127.0.0.1:47000"
)
RIG_TIMEOUT = positive("a number of seconds", MAX_RIG_TIMEOUT_S, "(a day), e.g. 10")
WAIT_US = positive("a number of microseconds", MAX_WAIT_US, f"({MAX_WAIT_US / 1e6:g} s)")


def serve_arguments(parser) -> None:
    parser.add_argument("case", help="built-in case name or case file")
    parser.add_argument(
        "--port", type=PORT, required=True,
        help="UDP port to listen on (0: any free one; the first line printed names it)",
    )  # fmt: skip
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on")
    parser.add_argument(
        "--rig-timeout", type=RIG_TIMEOUT, default=10.0, metavar="S",
        help="stop when the rig has sent nothing valid for S seconds (default 10)",
    )  # fmt: skip
    _plan_arguments(parser, "serve")


def rig_arguments(parser) -> None:
    parser.add_argument("case", help="built-in case name or case file")
    parser.add_argument("--server", type=SERVER, required=True, metavar="HOST:PORT")
    _plan_arguments(parser, "rig")


def _plan_arguments(parser, role: str) -> None:
    """The options ``serve`` and ``rig`` share: the case's output and changes, the wait."""
    parser.add_argument("--out", help=f"output folder (default runs/<case>-{role})")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE")
    parser.add_argument("--t-end", type=float, help="simulated time [s]")
    parser.add_argument(
        "--wait-us", type=WAIT_US, metavar="US",
        help="wait at most US microseconds each step for the other side's value of the "
        "step before, then hold the last one (default: half a step)",
    )  # fmt: skip
    parser.add_argument("--force", action="store_true", help="replace another case's results")


def _plan(args, role: str):
    """The case of ``serve`` / ``rig``, checked as ``run`` checks it (nothing written), and
    the wait for the other side [s] (None: half a step)."""
    from pathlib import Path

    from master.case import load_case
    from master.run import prepare

    overrides = list(args.set or [])
    if args.t_end is not None:
        overrides.append(f"simulation.t_end={args.t_end}")
    eff = load_case(args.case, [*overrides, "simulation.fields_interval=0"])
    if len(eff.pantographs) > 1:
        raise CaseError(
            f"{role} couples one pantograph; case {eff.name!r} has {len(eff.pantographs)}"
        )
    out = Path(args.out) if args.out else Path("runs") / f"{eff.name}-{role}"
    plan = prepare(eff, out, force=args.force)
    return plan, None if args.wait_us is None else args.wait_us * 1e-6


def _net(summary: dict) -> str:
    """The paced steps and the network's counts of a served or rig run, on one line."""
    rt = summary["realtime"]
    late = rt.get("lateness_us", {})
    return (
        f"{rt['steps']} paced steps of {rt['step_us']:g} us, {rt['deadline_misses']} deadline "
        f"misses, lateness p99.9 {late.get('p99.9', float('nan')):.0f} us; network "
        + ", ".join(f"{k} {v}" for k, v in summary["network"].items() if not isinstance(v, dict))
    )


def serve_main(args) -> int:
    plan, wait = _plan(args, "serve")
    sock = listen(args.host, args.port)

    def ready(address):
        print(f"serving {plan.case.name} on udp://{address[0]}:{address[1]}", flush=True)

    def rig_starts(address, step):
        print(f"rig {address[0]}:{address[1]} starts at step {step}", flush=True)

    summary = serve(plan, sock, wait=wait, rig_timeout=args.rig_timeout, ready=ready,
                    rig_starts=rig_starts)  # fmt: skip
    print(f"{plan.case.name} served: {_net(summary)}")
    print(f"results in {plan.out}/")
    return 0


def rig_main(args) -> int:
    plan, wait = _plan(args, "rig")
    summary = rig(plan, connect(args.server), wait=wait)
    rtt = summary["network"]["round_trip_us"]
    print(
        f"{plan.case.name} rig: {_net(summary)}; round trip p50 {rtt.get('p50', 0):.0f} / "
        f"p99.9 {rtt.get('p99.9', 0):.0f} / max {rtt.get('max', 0):.0f} us"
    )
    print(f"results in {plan.out}/")
    return 0
