"""What the package's tests share: the repository's paths and the `launch` executable.

The tests run against the installed package (`pip install` of the wheel, as .ci/run
does), and compare it with the command line of the same checkout. Under CI=true a
missing piece (the executable, pandas, iceoryx2) fails the test instead of skipping it.
"""

import csv
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[3]
SCENARIOS = REPO / "launch" / "scenarios"
IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")


def missing(what: str):
    """Fails under CI=true, skips elsewhere."""
    if IN_CI:
        pytest.fail(f"{what} (CI=true: a missing piece fails)")
    pytest.skip(what)


def _launch_exe():
    env = os.environ.get("HDDSERVO_LAUNCH")
    if env:
        return Path(env)
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    for profile in ("ci", "release", "debug"):
        p = target / profile / "launch"
        if p.exists():
            return p
    found = shutil.which("launch")
    return Path(found) if found else None


@pytest.fixture(scope="session")
def launch_exe():
    """The `launch` executable of this checkout ($HDDSERVO_LAUNCH, or target/ci|release|debug)."""
    exe = _launch_exe()
    if exe is None or not exe.exists():
        missing("no `launch` executable: build it (cargo build -p launch) or set HDDSERVO_LAUNCH")
    return exe


def read_trace(path: Path, like: dict) -> dict:
    """A trace file (truth.csv, telemetry.csv) as columns of the dtypes of `like` (by
    column name), every value parsed exactly: integers as integers, floats by numpy's
    correctly rounded parser (the file holds Rust's shortest round-trip text, which
    reads back to the same bits). The header is under "__header__"."""
    with open(path, newline="") as f:
        header = next(csv.reader(f))
    dtype = [(name, like[name].dtype if name in like else np.float64) for name in header]
    table = np.loadtxt(path, delimiter=",", skiprows=1, dtype=dtype, ndmin=1)
    out = {name: np.ascontiguousarray(table[name]) for name in header}
    out["__header__"] = header
    return out


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two arrays hold the same values bit for bit (NaN included)."""
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
