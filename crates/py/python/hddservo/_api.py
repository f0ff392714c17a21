"""The package's functions: thin wrappers of `hddservo._native`, which calls the project's
Rust code (the loaders, the drive model, the in-process loop, the lab), and the tables
they return."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Union

import numpy as np

from . import _native
from ._tables import Columns, frame, from_native, parse_csv, records

PathLike = Union[str, "os.PathLike[str]"]

#: What `drive=` and `controller=` take for the paper's built-in parameters.
PAPER = "paper"


def _source(path: Optional[PathLike]) -> Optional[str]:
    """A drive or controller argument: None or "paper" for the paper's, else a built-in
    controller's name or a file."""
    if path is None:
        return None
    p = os.fspath(path)
    return None if p == PAPER else p


def load_drive(path: PathLike) -> Dict[str, Any]:
    """Loads and checks a drive file (TOML, the schema of crates/plant-node/drives/paper.toml)
    with plant-node's loader, and returns it as a dict, every default filled in (units in
    the key names: `_hz`, `_s`, `_v`, `_um`, `_nm`).

    Raises ConfigError naming the field (its dotted path, `vcm.modes[0].freq_hz`), the
    value and the allowed range; its `field` attribute holds the dotted path."""
    return json.loads(_native.load_drive(os.fspath(path)))


def load_controller(path: PathLike) -> Dict[str, Any]:
    """Loads a controller: a built-in name ("paper", "tuned", "adaptive", "robust-notch",
    "decoupled": the files of crates/servo-node/controllers/, compiled in) or a file
    (TOML, the schema of crates/servo-node/controllers/paper.toml; a file whose path
    reads as a name is written "./name"), with servo-node's loader, and checks every
    value as servo-node does at start-up; returns it as a dict, every default filled in.

    Raises ConfigError naming the field, the value and the allowed range."""
    return json.loads(_native.load_controller(os.fspath(path)))


def bode(
    drive: Optional[PathLike] = None, points: int = 400, compensated: bool = False
) -> Columns:
    """The drive's frequency response from its continuous model (`plant-node bode`):
    `points` (2 to 1 000 000) log-spaced frequencies from 100 Hz to 20 kHz, both
    included. Columns: `freq_hz` (Hz), `vcm_mag_db` and `pzt_mag_db` (dB of µm/V),
    `vcm_phase_deg` and `pzt_phase_deg` (degrees, unwrapped). With `compensated` each path
    is multiplied by its resonance-compensation notches."""
    return from_native(_native.bode_table(_source(drive), int(points), bool(compensated)))


@dataclass
class LoopGain:
    """A loop measured by sine injection: `points` (columns `freq_hz` Hz, `re`, `im`,
    `mag_db` dB, `phase_deg` degrees unwrapped, `steady` bool) and `margins` (crossover
    Hz, phase margin degrees, gain margin dB, stability), as `launch delay` gives them."""

    points: Columns
    margins: Dict[str, Any]

    def frame(self):
        """The points as a pandas DataFrame."""
        return frame(self.points)


def loop_gain(
    path: str = "pzt",
    drive: Optional[PathLike] = None,
    controller: Optional[PathLike] = None,
    delay_periods: int = 0,
    told: bool = True,
    from_hz: float = 200.0,
    to_hz: float = 15_000.0,
    points: int = 48,
) -> LoopGain:
    """The loop gain L(jω) of the PZT loop (`path="pzt"`, γ = 1) or the VCM loop
    (`"vcm"`, γ = 0), measured on the in-process closed loop by sine injection, as
    `launch delay` measures it: the quiet drive behind a link delay of `delay_periods`
    whole periods (0 to 8), the controller told that delay (`told`) or not, at `points`
    log-spaced frequencies from `from_hz` to `to_hz` (Hz, below Nyquist, each rounded to
    a whole bin of the 100 ms window). The GIL is released while it runs."""
    pts, margins = _native.loop_gain(
        path,
        _source(drive),
        _source(controller),
        int(delay_periods),
        bool(told),
        float(from_hz),
        float(to_hz),
        int(points),
    )
    return LoopGain(points=from_native(pts), margins=json.loads(margins))


def replay(
    u_vcm_v=None,
    u_pzt_v=None,
    *,
    input: Optional[PathLike] = None,
    drive: Optional[PathLike] = None,
    seed: int = 1,
) -> Columns:
    """Drives the drive open loop (`plant-node replay`): command k (`u_vcm_v[k]`,
    `u_pzt_v[k]`, V, clipped by the amplifiers) for sample k, or a command file
    (`input=`, CSV `t_s,u_vcm_v,u_pzt_v`, checked line by line). `seed` seeds the
    drive's disturbances. Columns of `plant-node replay`'s output: `t_s` (s), `y_um`,
    `yv_um`, `yp_um`, `y_meas_um`, `d_um` (µm); row k is the drive at t_k, before command
    k acts (it acts from t_k + Td). The GIL is released while it runs."""
    if input is not None:
        if u_vcm_v is not None or u_pzt_v is not None:
            raise _native.ConfigError("give the commands or a command file, not both")
        return from_native(_native.replay_file(_source(drive), os.fspath(input), int(seed)))
    if u_vcm_v is None or u_pzt_v is None:
        raise _native.ConfigError("give u_vcm_v and u_pzt_v (V, one per sample), or input=")
    vcm = np.ascontiguousarray(u_vcm_v, dtype=np.float64).reshape(-1)
    pzt = np.ascontiguousarray(u_pzt_v, dtype=np.float64).reshape(-1)
    return from_native(
        _native.replay_commands(_source(drive), vcm.tobytes(), pzt.tobytes(), int(seed))
    )


@dataclass
class Run:
    """An in-process run of a scenario.

    - `truth`: the plant's truth, one numpy array per column of `truth.csv` (same names,
      same order, the field's own type: uint64 counters and stamps, float64 positions
      in µm and commands in V, int64 lateness, uint32 flags);
    - `telemetry`: the servo's telemetry, the columns of `telemetry.csv`;
    - `report`: `report.json`'s content (seeks with their settling times in ms,
      track-following PES in nm, the safety brief).

    The wall-clock stamps (`*_ns`) are 0: simulated time has none."""

    truth: Columns
    telemetry: Columns
    report: Dict[str, Any]

    @property
    def seeks(self) -> List[Dict[str, Any]]:
        """The report's seeks (`at_sample`, `from_um`, `to_um`, `length_um`,
        `settling_time_ms`, `overshoot_pct`, `rise_time_ms`, `pzt_stroke_um`)."""
        return self.report["seeks"]

    @property
    def track_following(self) -> List[Dict[str, Any]]:
        """The report's track-following stretches (`from_sample`, `to_sample`, `mean_nm`,
        `sigma_nm`, `three_sigma_nm`, ...)."""
        return self.report["track_following"]

    def truth_frame(self):
        """`truth` as a pandas DataFrame (truth.csv's columns)."""
        return frame(self.truth)

    def telemetry_frame(self):
        """`telemetry` as a pandas DataFrame (telemetry.csv's columns)."""
        return frame(self.telemetry)


def run(
    scenario: Optional[PathLike] = None, *, toml: Optional[str] = None, seed: Optional[int] = None
) -> Run:
    """Runs a scenario in process: the scenario file (default: launch/scenarios/default.toml
    as shipped), or its TOML text (`toml=`, paths in it relative to the working
    directory), checked as `launch run` checks it, then run as `launch run SCENARIO
    --transport inproc --clock lockstep` runs it: the launcher's one in-process runner
    (the servo's and the drive's tasks, sample by sample in simulated time), the same
    traces and report to the bit. `seed` replaces the scenario's seed.

    The GIL is released while it runs. Raises ConfigError for a refused scenario (naming
    the key), RunError for a loop that diverged (its `truth` and `telemetry` attributes
    hold the traces)."""
    if scenario is not None and toml is not None:
        raise _native.ConfigError("give a scenario file or its text, not both")
    try:
        truth, tele, report = _native.run_scenario(
            None if scenario is None else os.fspath(scenario),
            toml,
            None if seed is None else int(seed),
        )
    except _native.RunError as e:
        for name in ("truth", "telemetry"):
            if hasattr(e, name):
                setattr(e, name, from_native(getattr(e, name)))
        raise
    return Run(truth=from_native(truth), telemetry=from_native(tele), report=json.loads(report))


_TABLE1_COLUMNS = [
    "length_um",
    "conventional_ms",
    "proposed_ms",
    "proposed_no_delay_prediction_ms",
    "paper_conventional_ms",
    "paper_proposed_ms",
]


@dataclass
class Paper:
    """The paper's reproduction (`launch paper --json`): `report` as that JSON, `table1`
    its Table I as columns (`length_um` µm; settling times in ms, NaN where a seek
    never settled), and `track_following` (PES 3σ in nm, beside the paper's)."""

    report: Dict[str, Any]
    table1: Columns = field(init=False)

    def __post_init__(self):
        self.table1 = records(self.report["seek"], _TABLE1_COLUMNS)

    @property
    def track_following(self) -> Dict[str, Any]:
        """PES 3σ with the VCM alone and with both stages (nm), beside the paper's."""
        return self.report["track_following"]

    def table1_frame(self):
        """Table I as a pandas DataFrame."""
        return frame(self.table1)


def paper(
    drive: Optional[PathLike] = None, controller: Optional[PathLike] = None, seed: int = 1
) -> Paper:
    """Reproduces the paper's Table I and its track-following comparison in process
    (`launch paper`), on the drive and controller given (default: the paper's). The GIL
    is released while it runs (about 9 s of simulated time)."""
    return Paper(json.loads(_native.paper_report(_source(drive), _source(controller), int(seed))))


#: The integer columns of cases.csv (the others are numbers, str or bool).
_CASES_INTEGERS = ("case", "seed")


@dataclass
class Sweep:
    """A sweep (`launch sweep`): `cases`, the columns of `cases.csv` (one row per case:
    `case` and `seed` int64; `controller`, `mode`, `drive` str; `settled_5pct` and
    `settled_track` bool; every other column float64: `member` (NaN for a drive file),
    `length_um`, `overshoot_um`, `pzt_stroke_um` µm, `td_us` µs, `settling_5pct_ms`,
    `settling_track_ms`, `rise_time_ms` ms (NaN where not settled), `overshoot_pct`,
    the member's variations in %), `grid` (`sweep.json`'s resolved grid) and `summary`
    (`summary.txt`'s tables)."""

    cases: Columns
    grid: Dict[str, Any]
    summary: str

    def cases_frame(self):
        """`cases` as a pandas DataFrame."""
        return frame(self.cases)


def sweep(
    file: Optional[PathLike] = None,
    *,
    spec: Optional[Dict[str, Any]] = None,
    jobs: Optional[int] = None,
) -> Sweep:
    """Runs a sweep in process on `jobs` threads (default: every core): the sweep file
    (TOML, launch/sweeps/default.toml documents the keys), or the same keys as a dict
    (`spec={"lengths": {"values_um": [2.0]}, "modes": ["proposed"]}`; paths relative to
    the working directory), or every key at its default. The GIL is released while it
    runs. Raises ConfigError naming the key."""
    if file is not None and spec is not None:
        raise _native.ConfigError("give a sweep file or its keys, not both")
    text, grid, summary = _native.sweep_cases(
        None if file is None else os.fspath(file),
        None if spec is None else json.dumps(spec),
        None if jobs is None else int(jobs),
    )
    return Sweep(cases=parse_csv(text, _CASES_INTEGERS), grid=json.loads(grid), summary=summary)
