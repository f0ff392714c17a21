"""Replays a sequence of samples through the Python servo shell (examples/python/hdd_servo.py)
with the pd-law law (examples/python/pd_servo.py), on fake ports, and writes what it
answered: tests/tests/python_servo.rs compares it with servo-node's ServoTask on the same
samples.

    python replay_servo.py SAMPLES.csv SEEKS.csv CONTROLLER.toml OUT.csv

SAMPLES.csv and SEEKS.csv are wire traces (PositionSample, SeekRequest rows). Each sample
is offered as the only one waiting; every seek is waiting before the first sample. OUT.csv
has one row per sample offered: whether a command went out and what it and its telemetry
said (floats as repr, which reads back to the same bits).
"""

import csv
import ctypes
import sys
from collections import deque
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "examples" / "python"))

import hdd_servo  # noqa: E402
import pd_servo  # noqa: E402
from hdd_servo import w  # noqa: E402


class FakeSample:
    def __init__(self, payload):
        self._payload = payload
        self.payload_ptr = ctypes.addressof(payload)

    def payload(self):
        return ctypes.pointer(self._payload)

    def delete(self):
        pass


class FakeSubscriber:
    def __init__(self):
        self.waiting = deque()

    def receive(self):
        return FakeSample(self.waiting.popleft()) if self.waiting else None


class FakePublisher:
    def __init__(self):
        self.sent = []

    def loan_uninit(self):
        return self

    def write_payload(self, message):
        self.sent.append(type(message).from_buffer_copy(message))
        return self

    def send(self):
        pass


class FakeNotifier:
    def notify(self):
        pass


class FakePorts:
    def __init__(self):
        self.sample_sub = FakeSubscriber()
        self.reference_sub = FakeSubscriber()
        self.command_pub = FakePublisher()
        self.telemetry_pub = FakePublisher()
        self.command_notifier = FakeNotifier()

    def plant_present(self):
        return True


def read_rows(path, cls):
    out = []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            m = cls()
            for name, ctype in cls._fields_:
                v = row[name]
                setattr(m, name, float(v) if ctype is ctypes.c_double else int(v))
            out.append(m)
    return out


def main(samples_csv, seeks_csv, controller, out_csv):
    timing, edge, gate_cfg, user_law = hdd_servo.read_controller_file(controller)
    law = pd_servo.PdLaw(timing, user_law)
    ports = FakePorts()
    gate = hdd_servo.Gate(
        gate_cfg["window_fraction"] * gate_cfg["track_pitch_um"], gate_cfg["on_track_samples"]
    )
    servo = hdd_servo.Servo(law, ports, edge, gate)
    ports.reference_sub.waiting.extend(read_rows(seeks_csv, w.SeekRequest))
    columns = [
        "index",
        "sent",
        "seq",
        "u_vcm_v",
        "u_pzt_v",
        "flags",
        "skipped_total",
        "yr_um",
        "y_meas_um",
        "seeks_applied",
        "seeks_rejected",
        "samples_refused_total",
        "plant_restarts_total",
        "on_track",
    ]
    with open(out_csv, "w", newline="") as f:
        out = csv.writer(f)
        out.writerow(columns)
        for i, sample in enumerate(read_rows(samples_csv, w.PositionSample)):
            ports.sample_sub.waiting.append(sample)
            before = len(ports.command_pub.sent)
            s = servo.newest_sample()
            if s is not None:
                servo.drain_seeks()
                code = servo.on_sample(s, 0)
                if code is not None:
                    sys.exit(f"replay: the servo ended with {code} at row {i}")
            sent = len(ports.command_pub.sent) > before
            if not sent:
                out.writerow([i, 0] + [""] * (len(columns) - 2))
                continue
            c = ports.command_pub.sent[-1]
            t = ports.telemetry_pub.sent[-1]
            out.writerow(
                [
                    i,
                    1,
                    c.seq,
                    repr(c.u_vcm_v),
                    repr(c.u_pzt_v),
                    c.flags,
                    c.skipped_total,
                    repr(t.yr_um),
                    repr(t.y_meas_um),
                    t.seeks_applied,
                    t.seeks_rejected,
                    t.samples_refused_total,
                    t.plant_restarts_total,
                    t.on_track,
                ]
            )


if __name__ == "__main__":
    main(*sys.argv[1:5])
