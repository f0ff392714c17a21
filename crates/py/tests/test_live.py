"""The contract's structures, and a live read of a running lockstep instance over the
official iceoryx2 package that receives every sample."""

import ctypes
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import hddservo
from conftest import missing, read_trace, same_bits
from hddservo import hdd_servo_wire as wire
from hddservo.messages import DTYPES, STRUCTS, TOPICS, check

KINDS = {
    ctypes.c_uint64: np.uint64,
    ctypes.c_int64: np.int64,
    ctypes.c_uint32: np.uint32,
    ctypes.c_double: np.float64,
}


def test_the_contracts_structures_are_the_rust_messages_field_by_field():
    run = hddservo.run(toml='name = "t"\nclock = "lockstep"\nsamples = 10\n')
    traced = {"PlantTruth": run.truth, "ServoTelemetry": run.telemetry}
    assert sorted(STRUCTS) == sorted(hddservo.MESSAGES)
    assert wire.CONTRACT_VERSION == hddservo.CONTRACT_VERSION
    for name, s in STRUCTS.items():
        rust = hddservo.MESSAGES[name]
        assert s is getattr(wire, name), name  # the contract's own module, not a copy
        assert [f for f, _ in s._fields_] == rust["columns"], name
        assert ctypes.sizeof(s) == rust["size"] and ctypes.alignment(s) == rust["align"], name
        assert s.type_name() == rust["type_name"] == s.TYPE_NAME, name
        assert f"/v{hddservo.CONTRACT_VERSION}/" in s.type_name(), name
        # C layout rule: each field at the next multiple of its size, none implicit.
        offset = 0
        for f, t in s._fields_:
            assert getattr(s, f).offset == offset, (name, f)
            offset += ctypes.sizeof(t)
        assert offset == rust["size"], f"{name}: implicit padding"
        assert DTYPES[name].itemsize == rust["size"]
        if name in traced:
            # The field types are the trace columns' (which come from the Rust fields).
            for f, t in s._fields_:
                assert traced[name][f].dtype == KINDS[t], (name, f)
    assert TOPICS == {"sample": "PositionSample", "command": "Command",
                      "telemetry": "ServoTelemetry", "truth": "PlantTruth",
                      "reference": "SeekRequest"}


def test_a_structure_unlike_the_rust_message_is_refused_naming_what_differs():
    fields = list(wire.PlantTruth._fields_)
    fields[1] = (fields[1][0], ctypes.c_float)  # t_s as f32 (padded: the size stays)

    class PlantTruth(ctypes.Structure):
        _fields_ = fields

        @staticmethod
        def type_name():
            return wire.PlantTruth.TYPE_NAME

    with pytest.raises(ImportError, match=r"PlantTruth is not the Rust message.*fields .*'t_s', <class 'ctypes.c_float'>"):
        check(PlantTruth, hddservo.MESSAGES["PlantTruth"])


def _left_of(instance: str) -> list:
    """The iceoryx2 services and nodes (alive or dead) of `instance` still there."""
    import iceoryx2 as iox2

    cfg = iox2.config.global_config()
    names = [s.name().to_string() for s in iox2.Service.list(cfg, iox2.ServiceType.Ipc)]
    left = [n for n in names if n.startswith(f"hdd-servo/{instance}/")]
    for state in iox2.Node.list(iox2.ServiceType.Ipc, cfg):
        details = state[0].details
        name = details.name.as_str() if details is not None else ""
        if name.endswith(f".{instance}"):
            left.append(f"node {name} ({type(state).__name__})")
    return left


def _like(message: str) -> dict:
    dt = DTYPES[message]
    return {n: np.zeros(0, dtype=dt[n]) for n in dt.names}


def test_a_live_reader_receives_every_sample_of_a_lockstep_run(launch_exe, tmp_path):
    try:
        import iceoryx2  # noqa: F401
    except ImportError:
        missing("the official iceoryx2 package is not installed (pip install hddservo[live])")
    from hddservo.live import Reader

    instance = f"pylive-test-{os.getpid()}"
    # Fewer samples than the reader's buffer per service (wire.RECORDER_BUFFER, 4096): a
    # lockstep run goes as fast as the nodes can, which can outpace a Python reader (a
    # fresh-clone CI run at 40 000 samples lost about 3000 per service), and a buffer
    # that can hold the whole run makes the verdict the same on any host; the reader
    # still reads while the run goes.
    samples = 4_000
    assert samples < wire.RECORDER_BUFFER
    truth_csv, tele_csv = tmp_path / "truth.csv", tmp_path / "telemetry.csv"
    servo = subprocess.Popen(
        [str(launch_exe), "servo-node", "run", "--instance", instance, "--wait", "spin",
         "--trace", str(tele_csv), "--trace-capacity", str(samples), "--peer-timeout-s", "60"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
    )
    plant = None
    try:
        # The servo creates the services it reads and writes; the reader subscribes to
        # them before the plant exists, so that no sample can precede it.
        with Reader(instance, ["sample", "command", "telemetry"], open_timeout_s=60) as r:
            plant = subprocess.Popen(
                [str(launch_exe), "plant-node", "run", "--instance", instance,
                 "--clock", "lockstep", "--samples", str(samples), "--wait", "spin",
                 "--trace", str(truth_csv)],
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            )
            got = r.read_until_last(timeout_s=300)
            lost = dict(r.missing)
        assert plant.wait(120) == 0, plant.stdout.read().decode()
        assert servo.wait(120) == 0, servo.stdout.read().decode()
    finally:
        for p in (plant, servo):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    assert lost == {"sample": 0, "command": 0, "telemetry": 0}
    seq = np.arange(samples, dtype=np.uint64)
    for topic in ("sample", "command", "telemetry"):
        assert same_bits(got[topic]["seq"], seq), topic
    # What the reader saw is what the nodes recorded, message for message.
    truth = read_trace(truth_csv, _like("PlantTruth"))
    tele = read_trace(tele_csv, _like("ServoTelemetry"))
    for col in ("t_s", "y_meas_um", "published_ns"):
        assert same_bits(got["sample"][col], truth[col]), col
    for col in DTYPES["ServoTelemetry"].names:
        assert same_bits(got["telemetry"][col], tele[col]), col
    for col in ("u_vcm_v", "u_pzt_v", "sent_ns"):
        assert same_bits(got["command"][col], tele[col]), col
    assert got["sample"]["flags"][-1] & wire.FLAG_LAST
    # The reader's node, the nodes' and their services are gone.
    assert _left_of(instance) == []
