"""The frequency response, the replay, the loop gain, the paper's reproduction and
sweeps: the command line's figures, from Python."""

import io
import json
import subprocess

import numpy as np
import pytest

import hddservo
from conftest import REPO, missing, same_bits
from hddservo._tables import parse_csv


def cli(launch_exe, *args, timeout=600):
    return subprocess.run(
        [str(launch_exe), *map(str, args)], check=True, capture_output=True, text=True, timeout=timeout
    ).stdout


def test_bode_is_plant_node_bode(launch_exe):
    for compensated in (False, True):
        flags = ["--compensated"] if compensated else []
        theirs = parse_csv(cli(launch_exe, "plant-node", "bode", "--points", 50, *flags))
        ours = hddservo.bode(points=50, compensated=compensated)
        assert list(ours) == list(theirs)
        for col in ours:
            assert same_bits(ours[col], theirs[col]), col
    assert ours["freq_hz"][0] == 100.0 and ours["freq_hz"][-1] == 20_000.0


def test_bode_refuses_a_single_point():
    with pytest.raises(hddservo.ConfigError) as e:
        hddservo.bode(points=1)
    assert e.value.field == "points"


def test_replay_is_plant_node_replay(launch_exe, tmp_path):
    k = np.arange(2000)
    u_vcm = 0.5 * np.sin(2 * np.pi * k / 400)
    u_pzt = np.where(k > 1000, 0.25, 0.0)
    commands = tmp_path / "u.csv"
    with open(commands, "w") as f:
        f.write("t_s,u_vcm_v,u_pzt_v\n")
        for i in k:
            f.write(f"{float(i * 25e-6)!r},{float(u_vcm[i])!r},{float(u_pzt[i])!r}\n")
    out = tmp_path / "y.csv"
    cli(launch_exe, "plant-node", "replay", "--input", commands, "--output", out, "--seed", 3)
    theirs = parse_csv(out.read_text())
    ours = hddservo.replay(u_vcm, u_pzt, seed=3)
    from_file = hddservo.replay(input=commands, seed=3)
    assert list(ours) == list(theirs) == ["t_s", "y_um", "yv_um", "yp_um", "y_meas_um", "d_um"]
    for col in ours:
        assert same_bits(ours[col], theirs[col]), col
        assert same_bits(ours[col], from_file[col]), col


def test_replay_refuses_a_non_finite_command_by_index():
    with pytest.raises(hddservo.ConfigError, match=r"u_pzt_v\[2\] = NaN is not finite"):
        hddservo.replay([0.0, 0.0, 0.0], [0.0, 0.0, float("nan")])
    with pytest.raises(hddservo.ConfigError, match="u_vcm_v has 2 samples, u_pzt_v 3"):
        hddservo.replay([0.0, 0.0], [0.0, 0.0, 0.0])


def test_the_loop_gain_is_launch_delays_measurement(launch_exe):
    report = json.loads(cli(launch_exe, "delay", "--max-delay", 0, "--json"))
    ours = {p: hddservo.loop_gain(p) for p in ("pzt", "vcm")}
    for p, lg in ours.items():
        assert report["rows"][0][p]["told"] == lg.margins, p
        assert lg.margins["stable"] and lg.margins["phase_margin_deg"] > 0
        assert len(lg.points["freq_hz"]) == 48 and lg.points["steady"].all()
    measured = [m for m in report["points"] if m["delay_periods"] == 0 and m["told"]]
    assert sorted(m["path"] for m in measured) == ["pzt", "vcm"]
    for m in measured:
        lg = ours[m["path"]]
        for col in ("freq_hz", "re", "im", "mag_db", "phase_deg", "steady"):
            assert list(lg.points[col]) == [q[col] for q in m["points"]], (m["path"], col)


def test_paper_is_launch_paper(launch_exe):
    theirs = json.loads(cli(launch_exe, "paper", "--json"))
    ours = hddservo.paper()
    assert ours.report == theirs
    assert list(ours.table1["length_um"]) == [0.5, 2.0, 3.0, 5.0, 7.0, 10.0]
    assert list(ours.table1["paper_proposed_ms"]) == [0.25, 0.30, 0.30, 0.36, 0.40, 0.45]
    assert ours.track_following["pes_3sigma_dual_nm"] > 0


def test_a_sweep_gives_launch_sweeps_cases(launch_exe, tmp_path):
    out = tmp_path / "sweep"
    cli(launch_exe, "sweep", "--lengths-um", "0.5,2", "--mode", "proposed,conventional",
        "--out", out, "--no-progress")
    ours = hddservo.sweep(
        spec={"lengths": {"values_um": [0.5, 2.0]}, "modes": ["proposed", "conventional"]}, jobs=2
    )
    theirs = parse_csv((out / "cases.csv").read_text(), ("case", "seed"))
    assert list(ours.cases) == list(theirs)
    assert len(ours.cases["case"]) == 8
    assert ours.cases["case"].dtype == np.int64 and ours.cases["length_um"].dtype == np.float64
    assert ours.cases["settled_5pct"].dtype == bool and ours.cases["mode"][0] == "proposed"
    for col in ours.cases:
        a, b = ours.cases[col], theirs[col]
        assert a.dtype == b.dtype and (a.tobytes() == b.tobytes() if a.dtype != object else list(a) == list(b)), col
    assert ours.summary == (out / "summary.txt").read_text()
    assert ours.grid == json.loads((out / "sweep.json").read_text())["grid"]
    try:
        import pandas  # noqa: F401
    except ImportError:
        missing("pandas is not installed")
    assert list(ours.cases_frame().columns) == list(ours.cases)


def test_a_sweep_key_misspelt_is_refused_by_name():
    with pytest.raises(hddservo.ConfigError, match="valus_um"):
        hddservo.sweep(spec={"lengths": {"valus_um": [1.0]}})
