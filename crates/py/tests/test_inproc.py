"""An in-process run from Python is `launch run --transport inproc` of the same scenario,
to the sample: every column of truth.csv and telemetry.csv, bit for bit, and the same
report (seeks, settling, PES)."""

import json
import subprocess
import sys
import threading

import numpy as np
import pytest

import hddservo
from conftest import IN_CI, SCENARIOS, missing, read_trace, same_bits

LOCKSTEP = SCENARIOS / "lockstep.toml"


@pytest.fixture(scope="module")
def cli_run(launch_exe, tmp_path_factory):
    """`launch run lockstep.toml --transport inproc`: its run directory."""
    out = tmp_path_factory.mktemp("cli") / "run"
    subprocess.run(
        [str(launch_exe), "run", str(LOCKSTEP), "--transport", "inproc", "--out", str(out)],
        check=True,
        capture_output=True,
        timeout=600,
    )
    return out


@pytest.fixture(scope="module")
def py_run():
    return hddservo.run(LOCKSTEP)


def test_every_column_of_both_traces_is_the_launchers_to_the_bit(cli_run, py_run):
    for name, ours in (("truth.csv", py_run.truth), ("telemetry.csv", py_run.telemetry)):
        theirs = read_trace(cli_run / name, ours)
        assert theirs.pop("__header__") == list(ours), name
        assert len(ours["seq"]) == 120_000, name
        for col, values in ours.items():
            assert same_bits(values, theirs[col]), f"{name}: column {col}"
    # The PES a user computes is the same to the sample.
    pes = py_run.truth["y_um"] - py_run.truth["d_um"]
    assert np.isfinite(pes).all()


def test_the_seeks_and_the_pes_are_the_launchers_report(cli_run, py_run):
    report = json.loads((cli_run / "report.json").read_text())
    assert py_run.seeks == report["seeks"]
    assert py_run.track_following == report["track_following"]
    assert len(py_run.seeks) == 4 and all(s["settling_time_ms"] for s in py_run.seeks)
    assert py_run.track_following[0]["three_sigma_nm"] > 0
    # The rest of report.json too, but where the launcher wrote it.
    assert report.pop("run_dir") and py_run.report.pop("run_dir", None) is None
    assert py_run.report == report


def test_the_traces_have_the_messages_dtypes_and_make_dataframes(py_run):
    assert py_run.truth["seq"].dtype == np.uint64
    assert py_run.truth["lateness_ns"].dtype == np.int64
    assert py_run.truth["miss"].dtype == np.uint32
    assert py_run.telemetry["gamma"].dtype == np.float64
    try:
        import pandas  # noqa: F401
    except ImportError:
        missing("pandas is not installed")
    df = py_run.truth_frame()
    assert list(df.columns) == list(py_run.truth)
    assert len(df) == 120_000 and df["seq"].dtype == np.uint64
    assert (py_run.telemetry_frame()["seq"].to_numpy() == py_run.telemetry["seq"]).all()


def test_the_scenario_text_and_a_seed_run_as_the_file_would():
    text = (
        LOCKSTEP.read_text()
        .replace("samples = 120000", "samples = 48000", 1)
        .replace("disturbances_from_sample = 48000", "disturbances_from_sample = 0", 1)
        .replace("from_sample = 56000", "from_sample = 46000", 1)
        .replace("to_sample = 120000", "to_sample = 48000", 1)
    )
    a = hddservo.run(toml=text)
    b = hddservo.run(toml=text, seed=2)
    assert a.report["seed"] == 1 and b.report["seed"] == 2
    assert len(a.truth["seq"]) == 48000
    # The seed draws the runout and the noise; the same seed gives the same run.
    assert not same_bits(a.truth["d_um"], b.truth["d_um"])
    assert same_bits(a.truth["d_um"], hddservo.run(toml=text, seed=1).truth["d_um"])


def test_the_gil_is_released_while_a_run_computes():
    import time

    ticks = []
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            ticks.append(time.monotonic())
            for _ in range(1000):
                pass

    t = threading.Thread(target=spin)
    t.start()
    try:
        t0 = time.monotonic()
        hddservo._native.run_scenario(str(LOCKSTEP), None, None)
        t1 = time.monotonic()
    finally:
        stop.set()
        t.join()
    # Holding the GIL, the native call would let the other thread run only at its two
    # ends, within a switch interval (5 ms) of them: never 10 ms inside. The call holds
    # it only to load the scenario and to convert the tables, whose share of the call
    # varies with the host (a middle-half window once fell in the conversion); the run
    # itself releases it.
    assert sys.getswitchinterval() <= 0.005
    middle = [x for x in ticks if t0 + 0.010 < x < t1 - 0.010]
    assert len(middle) > 10, (len(middle), t1 - t0)


def test_a_drive_and_controller_that_disagree_on_td_raise_run_error(tmp_path):
    drive = (SCENARIOS.parent.parent / "crates/plant-node/drives/paper.toml").read_text()
    (tmp_path / "drive.toml").write_text(drive.replace("td_s = 10e-6", "td_s = 5e-6", 1))
    text = 'name = "td"\nclock = "lockstep"\nsamples = 100\ndrive = "drive.toml"\n'
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(hddservo.RunError, match="plant runs Ts = 25 µs, Td = 5 µs"):
        hddservo.run(tmp_path / "s.toml")
