"""A live reader of a running instance, over the official iceoryx2 Python package.

`Reader(instance, topics)` opens the instance's services (`hdd-servo/{instance}/{topic}`)
as an observer, never as a loop process: its iceoryx2 node is `pylive.{instance}`, a
role the launcher tells from a leak (a live foreign holder of the instance is named,
not removed) and that never makes the instance busy. It takes one of each service's four
subscriber slots, with the monitor's buffer (4096 messages, about 100 ms at 40 kHz); a
reader slower than the loop for longer than that loses the oldest messages, and says so
(`Reader.missing`). Safe overflow: the loop never waits for it.

Messages come back as numpy structured arrays of the contract's layout
(`hddservo.messages`), one field per column of the trace files.

Needs `pip install hddservo[live]` (iceoryx2 0.10.0, the nodes' version: the sample
header is internal, so both ends must run the same version).
"""

from __future__ import annotations

import ctypes
import time
from typing import Dict, Iterable, Optional

import numpy as np

from . import _native
from .messages import DTYPES, STRUCTS, TOPICS

#: The reader's iceoryx2 node role (its node is `pylive.{instance}`).
ROLE = "pylive"


def _iceoryx2():
    try:
        import iceoryx2
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "the live reader needs the official iceoryx2 package: "
            "pip install 'hddservo[live]' (iceoryx2==0.10.0, flatbuffers==25.12.19)"
        ) from e
    return iceoryx2


class Reader:
    """Subscribes to `topics` (of `sample`, `command`, `telemetry`, `truth`,
    `reference`) of a running instance. Waits up to `open_timeout_s` for each service to
    exist (a run that is starting). Use as a context manager, or call `close()`: a
    reader's node holds the instance's services until it is closed.

    >>> with Reader("lockstep", ["sample", "truth"]) as r:     # doctest: +SKIP
    ...     got = r.read_until_last(timeout_s=60)
    >>> got["sample"]["seq"][-1]                                # doctest: +SKIP
    119999
    """

    def __init__(
        self,
        instance: str,
        topics: Iterable[str] = ("sample",),
        *,
        buffer: int = _native.RECORDER_BUFFER,
        open_timeout_s: float = 10.0,
    ):
        iox2 = _iceoryx2()
        iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
        self.instance = instance
        self.topics = list(topics)
        for t in self.topics:
            if t not in TOPICS:
                raise _native.ConfigError(
                    f"topic = {t!r} is not a topic (allowed: {', '.join(TOPICS)})"
                )
        self._node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(f"{ROLE}.{instance}"))
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        self._services = {}
        self._subs = {}
        self._bufs: Dict[str, bytearray] = {t: bytearray() for t in self.topics}
        self._next_seq: Dict[str, Optional[int]] = {t: None for t in self.topics}
        #: Messages lost per topic: the gaps in `seq` (or `request_id`) seen so far.
        self.missing: Dict[str, int] = {t: 0 for t in self.topics}
        deadline = time.monotonic() + open_timeout_s
        try:
            for t in self.topics:
                self._open(iox2, t, buffer, deadline)
        except BaseException:
            self.close()
            raise

    def _open(self, iox2, topic: str, buffer: int, deadline: float) -> None:
        name = iox2.ServiceName.new(_native.service_name(self.instance, topic))
        struct = STRUCTS[TOPICS[topic]]
        while True:
            try:
                service = (
                    self._node.service_builder(name).publish_subscribe(struct).open()
                )
                break
            except iox2.PublishSubscribeOpenError as e:
                # DoesNotExist while the run starts; anything else is final.
                if "DoesNotExist" not in repr(e) and "InternalFailure" not in repr(e):
                    raise
                if time.monotonic() > deadline:
                    raise TimeoutError(
                        f"no service `{_native.service_name(self.instance, topic)}`: "
                        f"is an instance `{self.instance}` running?"
                    ) from e
                time.sleep(0.005)
        self._services[topic] = service
        self._subs[topic] = service.subscriber_builder().buffer_size(buffer).create()

    def _drain(self, topic: str, limit: Optional[int]) -> int:
        sub = self._subs[topic]
        buf = self._bufs[topic]
        size = DTYPES[TOPICS[topic]].itemsize
        n = 0
        while limit is None or n < limit:
            sample = sub.receive()
            if sample is None:
                break
            buf += ctypes.string_at(sample.payload_ptr, size)
            sample.delete()
            n += 1
        return n

    def _take(self, topic: str) -> np.ndarray:
        dtype = DTYPES[TOPICS[topic]]
        buf = self._bufs[topic]
        arr = np.frombuffer(bytes(buf), dtype=dtype)
        buf.clear()
        if len(arr):
            key = "request_id" if topic == "reference" else "seq"
            seq = arr[key].astype(np.int64)
            expected = self._next_seq[topic]
            first = int(seq[0]) if expected is None else expected
            steps = np.diff(np.concatenate(([first - 1], seq)))
            # A gap of g > 1 is g - 1 messages lost (a new plant starting at 0 is not).
            self.missing[topic] += int(np.sum(steps[steps > 1] - 1))
            self._next_seq[topic] = int(seq[-1]) + 1
        return arr

    def poll(self, limit: Optional[int] = None) -> Dict[str, np.ndarray]:
        """Everything waiting now (at most `limit` per topic), as a structured array
        per topic (possibly empty)."""
        out = {}
        for t in self.topics:
            self._drain(t, limit)
            out[t] = self._take(t)
        return out

    def read_until_last(self, timeout_s: float = 60.0) -> Dict[str, Dict[str, np.ndarray]]:
        """Reads until the plant's last sample of the run (`sample` with FLAG_LAST) and,
        for `truth`, `command` and `telemetry`, their message of that sample; returns
        everything read, as columns per topic (the trace files' columns). Needs the
        `sample` topic. Raises TimeoutError after `timeout_s` without the end (the
        partial read is in the exception's `partial` attribute)."""
        if "sample" not in self.topics:
            raise _native.ConfigError("read_until_last needs the `sample` topic (its last sample ends the run)")
        chunks: Dict[str, list] = {t: [] for t in self.topics}
        last_seq: Optional[int] = None
        deadline = time.monotonic() + timeout_s

        def reached(t: str) -> bool:
            if t in ("sample", "reference"):
                return True
            return bool(chunks[t]) and int(chunks[t][-1]["seq"][-1]) >= last_seq

        while last_seq is None or not all(reached(t) for t in self.topics):
            got = 0
            for t in self.topics:
                got += self._drain(t, 4096)
                arr = self._take(t)
                if not len(arr):
                    continue
                chunks[t].append(arr)
                if t == "sample" and last_seq is None:
                    flagged = np.nonzero(arr["flags"] & _native.FLAG_LAST)[0]
                    if len(flagged):
                        last_seq = int(arr["seq"][flagged[0]])
            if got == 0:
                if time.monotonic() > deadline:
                    err = TimeoutError(
                        f"no end of the run of `{self.instance}` within {timeout_s} s"
                    )
                    err.partial = _columns(chunks)
                    raise err
                time.sleep(0)
        return _columns(chunks)

    def close(self) -> None:
        """Releases the subscribers, the services and the node (idempotent)."""
        for sub in self._subs.values():
            sub.delete()
        self._subs.clear()
        self._services.clear()
        self._node = None

    def __enter__(self) -> "Reader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _columns(chunks: Dict[str, list]) -> Dict[str, Dict[str, np.ndarray]]:
    out = {}
    for t, parts in chunks.items():
        dtype = DTYPES[TOPICS[t]]
        arr = np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)
        out[t] = {name: np.ascontiguousarray(arr[name]) for name in dtype.names}
    return out
