"""A servo of your own, in Python: the servo's side of the wire contract
(crates/wire/CONTRACT.md) on iceoryx2's official Python binding (PyPI iceoryx2 0.10.0,
the Rust crate's version), around any control law.

It does what servo-node's task does with each sample (crates/servo-node/src/task), so
that a law written in Python meets the drive exactly as a Rust one does: it takes the
newest sample, checks the plant's timing, detects a plant restart, applies the seeks
due, refuses a non-finite or out-of-range measurement (holding the last command for a
few samples, then falling silent so that the drive's watchdog takes over), coasts the
law over samples it did not see, resynchronises it while the drive is in a safe state,
keeps the write gate, and sends the command first, then the telemetry. It ends after
the plant's last sample (FLAG_LAST), on SIGINT or SIGTERM (exit 0), or when the plant
is gone (exit 3); a service of another contract version ends it with exit 4.

A law is any object with:

    ts_s, td_s, delay_periods      the timing it was designed for
    seek(yr_um) -> bool            a new target; False: refused
    reference_um() -> float        the reference in force
    step(y_meas_um) -> (u_vcm_v, u_pzt_v)
    telemetry() -> 8 floats        its own ServoTelemetry fields after the last step, in
                                   order: yv_hat_um, vv_hat_um_per_s, yp_hat_um,
                                   vp_hat_um_per_s, gamma, zeta1, u1_law_v, u2_law_v
                                   (0.0 for those it has not)
    coast()                        a sample without a measurement
    resync(y_um, v_um_per_s)       the drive's state was lost: start again from there

examples/python/pd_servo.py is one (the Rust example examples/pd-law's law).
"""

import ctypes
import os
import signal
import struct
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "crates" / "wire" / "python"))

import iceoryx2 as iox2  # noqa: E402

import hdd_servo_wire as w  # noqa: E402

# iceoryx2 says on stderr that it found no config file and uses its defaults, which is
# what every node of the project wants; errors still print. IOX2_LOG_LEVEL overrides.
iox2.set_log_level_from_env_or(iox2.LogLevel.Error)

# Most samples without a measurement the law is coasted over (1 ms at 40 kHz); after a
# longer outage it is resynchronised instead (servo-node's MAX_COAST_SAMPLES).
MAX_COAST_SAMPLES = 40
# No sample for this long, and no plant publishing: the plant is gone, s.
PLANT_GONE_AFTER_S = 0.1
# No first sample within this: no plant, s (servo-node's --peer-timeout-s default).
FIRST_SAMPLE_WITHIN_S = 30.0

_MEMMOVE = ctypes.memmove
_PACK_COMMAND = struct.Struct(w.Command.STRUCT_FORMAT).pack_into
_PACK_TELEMETRY = struct.Struct(w.ServoTelemetry.STRUCT_FORMAT).pack_into

EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2
EXIT_PEER = 3
EXIT_CONTRACT = 4


class ContractError(Exception):
    """A service of another contract version (iceoryx2's IncompatibleTypes)."""


def open_pubsub(node, instance, cls):
    """Opens (or creates) the service of message `cls` with the contract's QoS."""
    name = w.service_name(instance, cls.TOPIC)
    builder = (
        node.service_builder(iox2.ServiceName.new(name))
        .publish_subscribe(cls)
        .enable_safe_overflow(bool(w.SAFE_OVERFLOW))
        .history_size(w.HISTORY_SIZE)
        .subscriber_max_buffer_size(cls.SUBSCRIBER_MAX_BUFFER_SIZE)
        .subscriber_max_borrowed_samples(w.SUBSCRIBER_MAX_BORROWED_SAMPLES)
        .max_publishers(cls.MAX_PUBLISHERS)
        .max_subscribers(w.MAX_SUBSCRIBERS)
        .max_nodes(w.MAX_NODES)
    )
    try:
        return builder.open_or_create()
    except iox2.PublishSubscribeOpenOrCreateError as e:
        if "IncompatibleTypes" in repr(e):
            raise ContractError(
                f"contract mismatch on `{name}`: this servo speaks contract "
                f"v{w.CONTRACT_VERSION} ({cls.type_name()}), the service was created "
                "by a node of another version"
            ) from e
        raise


def open_event(node, instance, topic):
    """Opens (or creates) the event service beside `topic`, with the contract's QoS."""
    name = w.service_name(instance, topic)
    return (
        node.service_builder(iox2.ServiceName.new(name))
        .event()
        .max_notifiers(w.EVENT_MAX_NOTIFIERS)
        .max_listeners(w.EVENT_MAX_LISTENERS)
        .max_nodes(w.MAX_NODES)
        .open_or_create()
    )


def another_servo_alive(instance):
    """The pid of a live node `servo.{instance}` of another process (one servo per
    instance: the instance guard's rule), or None."""
    me = w.node_name(w.SERVO_ROLE, instance)
    for state in iox2.Node.list(iox2.ServiceType.Ipc, iox2.config.global_config()):
        if not isinstance(state, iox2.NodeState.Alive):
            continue
        d = state._0.details
        if d is not None and d.name.as_str() == me and d.process_id != os.getpid():
            return d.process_id
    return None


class Ports:
    """The servo's ports, created in the contract's order: everything, then the Command
    publisher last (readiness)."""

    def __init__(self, instance):
        self.node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(w.node_name(w.SERVO_ROLE, instance)))
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        node = self.node
        self.reference_svc = open_pubsub(node, instance, w.SeekRequest)
        self.sample_svc = open_pubsub(node, instance, w.PositionSample)
        self.telemetry_svc = open_pubsub(node, instance, w.ServoTelemetry)
        self.command_svc = open_pubsub(node, instance, w.Command)
        self.command_event = open_event(node, instance, w.Command.TOPIC)
        self.reference_sub = (
            self.reference_svc.subscriber_builder().buffer_size(w.REFERENCE_BUFFER).create()
        )
        self.sample_sub = self.sample_svc.subscriber_builder().buffer_size(w.LOOP_BUFFER).create()
        self.telemetry_pub = self.telemetry_svc.publisher_builder().create()
        self.command_notifier = self.command_event.notifier_builder().create()
        self.command_pub = None

    def become_ready(self):
        """Creates the Command publisher: the plant and the launcher see the servo ready."""
        self.command_pub = self.command_svc.publisher_builder().create()

    def plant_present(self):
        """Whether a plant still publishes samples."""
        self.node.try_cleanup_dead_nodes()
        return self.sample_svc.dynamic_config.number_of_publishers > 0

    def close(self):
        """Drops the ports, the Command publisher first (not ready any more)."""
        for name in (
            "command_pub",
            "command_notifier",
            "telemetry_pub",
            "sample_sub",
            "reference_sub",
        ):
            port = getattr(self, name, None)
            if port is not None:
                port.delete()
                setattr(self, name, None)


class Gate:
    """The write gate: |PES| within the window for `need` trusted samples in a row."""

    def __init__(self, window_um, need):
        self.window_um = window_um
        self.need = need
        self.run = 0

    def update(self, pes_um, trusted):
        if trusted and abs(pes_um) <= self.window_um:
            self.run += 1
        else:
            self.run = 0
        return self.run >= self.need


class Counts:
    """What the servo counted (its telemetry's totals, and its summary)."""

    def __init__(self):
        self.answered = 0
        self.skipped = 0
        self.seeks_applied = 0
        self.seeks_rejected = 0
        self.refused = 0
        self.plant_restarts = 0
        self.resyncs = 0
        self.safe_state_samples = 0
        self.stale = 0


class Servo:
    """The servo around `law`: one call of `serve` runs it to the end."""

    def __init__(self, law, ports, edge, gate, release_retract=False):
        self.law = law
        self.ports = ports
        self.max_abs_y_um = edge["max_abs_y_um"]
        self.hold_refused = edge["hold_refused_samples"]
        self.gate = gate
        self.release_retract = release_retract
        self.counts = Counts()
        self.seeks = []  # (at_seq, arrival, yr_um), sorted
        self.arrivals = 0
        self.timing = None
        # The plant served now.
        self.run_id = None
        self.first_seen = None
        self.last_seen = None
        self.last_answered = None
        self.prev_meas = None
        self.refused_run = 0
        self.blind = 0
        self.resync_pending = False
        self.passed_over = None  # (run id, seq) of the first sample passed over
        self.next_seq = None  # the seq the fast path takes
        self.sample_buf = w.PositionSample()
        self.sample_addr = ctypes.addressof(self.sample_buf)
        self.sample_size = ctypes.sizeof(w.PositionSample)
        self.last_command = None  # (u_vcm_v, u_pzt_v) sent last
        self.command = w.Command()
        self.telemetry = w.ServoTelemetry()
        self.law_telemetry = (0.0,) * 8
        self.stop = False

    # ---- the sample loop -------------------------------------------------------------

    def newest_sample(self):
        """Drains the sample subscriber: the newest new sample as a tuple, or None. Each
        sample is copied out of shared memory at once (one memmove) and released: a
        subscriber may hold only SUBSCRIBER_MAX_BORROWED_SAMPLES."""
        sub = self.ports.sample_sub
        buf, addr, size, memmove = self.sample_buf, self.sample_addr, self.sample_size, _MEMMOVE
        newest = None
        first_passed_over = None
        while True:
            sample = sub.receive()
            if sample is None:
                break
            memmove(addr, sample.payload_ptr, size)
            sample.delete()
            s = (
                buf.seq,
                buf.y_meas_um,
                buf.published_ns,
                buf.ts_ns,
                buf.td_ns,
                buf.flags,
                buf.safe_state,
                buf.plant_run_id,
                buf.delay_periods,
            )
            if s[0] == self.last_seen and s[7] == self.run_id:
                self.counts.stale += 1
                continue
            if newest is not None and first_passed_over is None:
                first_passed_over = newest
            newest = s
        if first_passed_over is not None and self.passed_over is None:
            self.passed_over = (first_passed_over[7], first_passed_over[0])
        return newest

    def drain_seeks(self):
        sub = self.ports.reference_sub
        while True:
            sample = sub.receive()
            if sample is None:
                return
            r = sample.payload().contents
            at_seq, yr_um = r.at_seq, r.yr_um
            del r
            sample.delete()
            if yr_um != yr_um or yr_um in (float("inf"), float("-inf")):
                self.counts.seeks_rejected += 1
                continue
            self.arrivals += 1
            self.seeks.append((at_seq, self.arrivals, yr_um))
            self.seeks.sort()

    def serve(self):
        """Runs to the last sample, a stop, or the plant's loss; the exit code."""
        started = time.monotonic()
        idle_since = started
        seen_any = False
        polls = 0
        newest_sample, drain_seeks, on_sample = self.newest_sample, self.drain_seeks, self.on_sample
        monotonic_ns = time.monotonic_ns
        while not self.stop:
            s = newest_sample()
            if s is None:
                polls += 1
                if polls & 1023:
                    continue
                now = time.monotonic()
                if now - idle_since > PLANT_GONE_AFTER_S:
                    idle_since = now
                    if seen_any and not self.ports.plant_present():
                        print("pd-servo: the plant is gone; stopping", file=sys.stderr)
                        return EXIT_PEER
                    if not seen_any and now - started > FIRST_SAMPLE_WITHIN_S:
                        print("pd-servo: no plant published within "
                              f"{FIRST_SAMPLE_WITHIN_S} s", file=sys.stderr)
                        return EXIT_PEER
                continue
            received_ns = monotonic_ns()
            if polls:
                polls = 0
                idle_since = time.monotonic()
            seen_any = True
            drain_seeks()
            code = on_sample(s, received_ns)
            if code is not None:
                return code
            if s[5] & w.FLAG_LAST:
                return 0
        return 0

    # ---- one sample (servo-node's ServoTask::on_sample) ------------------------------

    def check_timing(self, ts_ns, td_ns, delay):
        law = self.law
        return (
            abs(ts_ns * 1e-9 - law.ts_s) <= 1e-9
            and abs(td_ns * 1e-9 - law.td_s) <= 1e-9
            and delay == law.delay_periods
        )

    def on_sample(self, s, received_ns):
        seq, y, published_ns, ts_ns, td_ns, flags, safe_state, run_id, delay = s
        if (
            seq == self.next_seq
            and run_id == self.run_id
            and safe_state == 0
            and (ts_ns, td_ns, delay) == self.timing
            and abs(y) <= self.max_abs_y_um
            and not self.resync_pending
            and not (self.seeks and self.seeks[0][0] <= seq)
        ):
            # The sample after the last one seen, of the same plant and timing, accepted,
            # no seek due, no resync: what the general path below does with it.
            self.passed_over = None
            self.last_seen = seq
            self.next_seq = seq + 1
            self.refused_run = 0
            law = self.law
            u_vcm, u_pzt = law.step(y)
            self.blind = 0
            self.prev_meas = (seq, y)
            yr = law.reference_um()
            on_track = self.gate.update(y - yr, True)
            self.last_command = (u_vcm, u_pzt)
            self.answer(s, u_vcm, u_pzt, y, yr, 0, on_track, received_ns, True)
            return None
        code = self.on_any_sample(s, received_ns)
        self.next_seq = None if self.last_seen is None else self.last_seen + 1
        return code

    def on_any_sample(self, s, received_ns):
        seq, y, published_ns, ts_ns, td_ns, flags, safe_state, run_id, delay = s
        timing = (ts_ns, td_ns, delay)
        if self.timing is None:
            if not self.check_timing(*timing):
                law = self.law
                print(
                    f"pd-servo: the plant's timing (Ts {ts_ns} ns, Td {td_ns} ns, D {delay}) "
                    f"is not the law's (Ts {law.ts_s} s, Td {law.td_s} s, D {law.delay_periods})",
                    file=sys.stderr,
                )
                return EXIT_BAD_INPUT
            self.timing = timing
            timing_ok = True
        else:
            timing_ok = timing == self.timing or self.check_timing(*timing)

        if self.last_seen is None:
            self.run_id = run_id
            self.resync_pending = seq > 0
        elif run_id != self.run_id or seq < self.last_seen:
            self.counts.plant_restarts += 1
            self.run_id = run_id
            self.first_seen = None
            self.last_answered = None
            self.prev_meas = None
            self.refused_run = 0
            self.blind = 0
            self.resync_pending = True
            self.last_seen = None
        unseen = 0 if self.last_seen is None else max(0, seq - (self.last_seen + 1))
        if self.first_seen is None:
            # The first of this plant's samples received: one passed over for this one.
            po = self.passed_over
            self.first_seen = po[1] if po is not None and po[0] == run_id and po[1] <= seq else seq
        self.passed_over = None
        self.last_seen = seq
        self.blind += unseen

        law = self.law
        seeks = self.seeks
        while seeks and seeks[0][0] <= seq:
            if law.seek(seeks.pop(0)[2]):
                self.counts.seeks_applied += 1
            else:
                self.counts.seeks_rejected += 1

        if not (timing_ok and abs(y) <= self.max_abs_y_um):
            return self.refuse(s, unseen, received_ns)
        self.refused_run = 0

        safe = safe_state != w.SAFE_NONE
        self.coast_over(unseen)
        if self.resync_pending or safe:
            v = 0.0
            pm = self.prev_meas
            if pm is not None and safe and not self.resync_pending and pm[0] + 1 == seq:
                v = (y - pm[1]) / law.ts_s
            law.resync(y, v)
            self.counts.resyncs += 1
            self.resync_pending = False
        if safe:
            self.counts.safe_state_samples += 1
        u_vcm, u_pzt = law.step(y)
        self.blind = 0
        self.prev_meas = (seq, y)
        yr = law.reference_um()
        on_track = self.gate.update(y - yr, not safe)
        reset = self.release_retract and safe_state in (w.SAFE_RETRACT, w.SAFE_PARKED)
        self.last_command = (u_vcm, u_pzt)
        self.answer(s, u_vcm, u_pzt, y, yr, w.CMD_RESET if reset else 0, on_track, received_ns,
                    True)
        return None

    def coast_over(self, n):
        if self.resync_pending or n == 0:
            return
        if self.blind > MAX_COAST_SAMPLES:
            self.resync_pending = True
            return
        for _ in range(n):
            self.law.coast()

    def refuse(self, s, unseen, received_ns):
        self.counts.refused += 1
        self.gate.run = 0
        self.refused_run += 1
        self.prev_meas = None
        self.blind += 1
        self.coast_over(unseen + 1)
        if self.refused_run <= self.hold_refused and self.last_answered is not None:
            u_vcm, u_pzt = self.last_command
            t = self.telemetry
            self.answer(s, u_vcm, u_pzt, t.y_meas_um, t.yr_um, 0, False, received_ns, False)
        # Else silent: the drive's watchdog takes over.
        return None

    def answer(self, s, u_vcm, u_pzt, y_used, yr, flags, on_track, received_ns, stepped):
        """Sends the command, then the telemetry, of sample `s` (each packed in one call:
        the generated STRUCT_FORMAT); `stepped`: the law ran (else its telemetry is the
        last answer's)."""
        seq = s[0]
        c = self.counts
        start = self.last_answered + 1 if self.last_answered is not None else self.first_seen
        if seq > start:
            c.skipped += seq - start
        self.last_answered = seq
        c.answered += 1
        ports = self.ports
        cmd = self.command
        sent_ns = time.monotonic_ns()
        _PACK_COMMAND(cmd, 0, seq, u_vcm, u_pzt, received_ns, sent_ns, c.skipped, flags, 0)
        ports.command_pub.loan_uninit().write_payload(cmd).send()
        ports.command_notifier.notify()
        if stepped:
            self.law_telemetry = self.law.telemetry()
        t = self.telemetry
        _PACK_TELEMETRY(
            t, 0, seq, yr, y_used, *self.law_telemetry, u_vcm, u_pzt, s[2], received_ns,
            sent_ns, sent_ns - received_ns, c.skipped, c.seeks_applied, c.seeks_rejected,
            c.refused, c.plant_restarts, w.MODE_USER, 1 if on_track else 0,
        )
        ports.telemetry_pub.loan_uninit().write_payload(t).send()


def read_controller_file(path):
    """The controller file's tables a servo needs: [timing], [edge], [write_gate] (the
    defaults of servo-node's ControllerConfig where left out) and [user_law]."""
    try:
        import tomllib
    except ImportError:  # Python < 3.11
        sys.exit("pd-servo: reading the controller file needs Python 3.11 or later (tomllib)")
    with open(path, "rb") as f:
        doc = tomllib.load(f)
    timing = {"ts_s": 25e-6, "td_s": 10e-6, "delay_periods": 0, **doc.get("timing", {})}
    edge = {"max_abs_y_um": 50_000.0, "hold_refused_samples": 4, **doc.get("edge", {})}
    gate = {"track_pitch_um": 0.25, "window_fraction": 0.1, "on_track_samples": 5,
            **doc.get("write_gate", {})}
    return timing, edge, gate, doc.get("user_law", {})


def run(make_law, instance, controller_file, release_retract=False, quiet=False):
    """Runs a servo of `make_law(timing, user_law)` on `instance`; returns the exit code."""
    timing, edge, gate_cfg, user_law = read_controller_file(controller_file)
    law = make_law(timing, user_law)
    other = another_servo_alive(instance)
    if other is not None:
        print(f"pd-servo: instance `{instance}` has a servo already (pid {other})",
              file=sys.stderr)
        return 15
    try:
        ports = Ports(instance)
    except ContractError as e:
        print(f"pd-servo: {e}", file=sys.stderr)
        return EXIT_CONTRACT
    gate = Gate(gate_cfg["window_fraction"] * gate_cfg["track_pitch_um"],
                gate_cfg["on_track_samples"])
    servo = Servo(law, ports, edge, gate, release_retract)

    def on_signal(signum, frame):
        servo.stop = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    ports.become_ready()
    t0 = time.monotonic()
    try:
        code = servo.serve()
    finally:
        ports.close()
    wall_s = time.monotonic() - t0
    c = servo.counts
    if not quiet:
        rate = c.answered / wall_s if wall_s > 0 else 0.0
        print(
            f"pd-servo: instance {instance}: answered {c.answered} samples ({rate:.0f}/s), "
            f"skipped {c.skipped}, refused {c.refused}, seeks {c.seeks_applied} applied "
            f"{c.seeks_rejected} refused, plant restarts {c.plant_restarts}, "
            f"resyncs {c.resyncs}, {wall_s:.3f} s"
        )
    return code
