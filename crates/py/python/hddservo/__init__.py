"""hddservo: the dual-stage HDD servo of this repository, from Python.

The functions call the project's own Rust code (a compiled extension, `hddservo._native`),
the same code the command line runs:

- `load_drive`, `load_controller`: the drive and controller files, checked, as dicts;
- `bode`: the drive's frequency response; `loop_gain`: a loop measured by sine injection;
- `replay`: the drive open loop under a command sequence;
- `run`: a scenario in process, with the columns of `truth.csv` and `telemetry.csv`
  and the report of `launch run --transport inproc`;
- `paper`, `sweep`: `launch paper` and `launch sweep`;
- `hddservo.live.Reader`: a live reader of a running instance, over the official
  iceoryx2 package (`pip install hddservo[live]`).

Tables are dicts of numpy arrays; each result's `*_frame()` gives a pandas DataFrame
where pandas is installed. Errors are `ConfigError` (a file or an argument refused; the
message names the field) and `RunError` (a run that could not be built or diverged).
Long calls release the GIL.

>>> import hddservo
>>> r = hddservo.run("launch/scenarios/lockstep.toml")        # doctest: +SKIP
>>> [s["settling_time_ms"] for s in r.seeks]                  # doctest: +SKIP
[0.175, 0.3, 0.425, 0.525]
"""

from importlib.metadata import PackageNotFoundError, version

from ._api import (
    PAPER,
    LoopGain,
    Paper,
    Run,
    Sweep,
    bode,
    load_controller,
    load_drive,
    loop_gain,
    paper,
    replay,
    run,
    sweep,
)
from ._native import CONTRACT_VERSION, MESSAGES, ConfigError, RunError

try:
    __version__ = version("hddservo")
except PackageNotFoundError:  # pragma: no cover - imported from a source tree
    __version__ = "0+unknown"

__all__ = [
    "CONTRACT_VERSION",
    "MESSAGES",
    "PAPER",
    "ConfigError",
    "LoopGain",
    "Paper",
    "Run",
    "RunError",
    "Sweep",
    "bode",
    "load_controller",
    "load_drive",
    "loop_gain",
    "paper",
    "replay",
    "run",
    "sweep",
]
