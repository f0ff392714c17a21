"""Drive, controller and scenario files: loaded by the Rust loaders, refused with the
loader's message naming the field."""

import pytest

import hddservo
from conftest import REPO

DRIVES = REPO / "crates" / "plant-node" / "drives"
CONTROLLERS = REPO / "crates" / "servo-node" / "controllers"


def test_the_shipped_drive_and_controller_files_load_with_every_key():
    d = hddservo.load_drive(DRIVES / "paper.toml")
    assert d["timing"] == {"ts_s": 25e-6, "td_s": 10e-6}
    assert [r["freq_hz"] for r in d["pzt"]["resonances"]] == [6800.0, 8800.0]
    c = hddservo.load_controller(CONTROLLERS / "paper.toml")
    assert c["timing"]["ts_s"] == 25e-6
    assert c["mode"] == "proposed"


def test_a_built_in_controller_is_its_shipped_file_and_a_wrong_name_lists_the_names():
    assert hddservo.load_controller("adaptive") == hddservo.load_controller(
        CONTROLLERS / "adaptive.toml"
    )
    assert hddservo.load_controller("adaptive")["adaptive"]["enabled"] is True
    with pytest.raises(hddservo.ConfigError, match="built in: paper, tuned, adaptive"):
        hddservo.load_controller("adaptiv")


def test_a_drive_value_out_of_range_names_its_field(tmp_path):
    text = (DRIVES / "paper.toml").read_text().replace("td_s = 10e-6", "td_s = 30e-6", 1)
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    with pytest.raises(hddservo.ConfigError) as e:
        hddservo.load_drive(bad)
    assert e.value.field == "timing.td_s"
    assert str(e.value).startswith("timing.td_s = 0.00003 is out of range")
    assert isinstance(e.value, ValueError)


def test_an_unknown_drive_key_is_refused_by_name(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((DRIVES / "paper.toml").read_text() + "\n[extra]\nspeed = 1\n")
    with pytest.raises(hddservo.ConfigError, match="extra"):
        hddservo.load_drive(bad)


def test_a_controller_value_out_of_range_names_its_field(tmp_path):
    bad = tmp_path / "c.toml"
    bad.write_text("[timing]\nts_s = -25e-6\n")
    with pytest.raises(hddservo.ConfigError) as e:
        hddservo.load_controller(bad)
    assert e.value.field == "timing.ts_s"
    assert "timing.ts_s" in str(e.value)


def test_a_missing_file_is_an_error_that_names_it(tmp_path):
    with pytest.raises(hddservo.ConfigError, match="nowhere.toml"):
        hddservo.load_controller(tmp_path / "nowhere.toml")


def test_a_refused_scenario_names_its_key():
    with pytest.raises(hddservo.ConfigError) as e:
        hddservo.run(toml='name = "t"\nclock = "lockstep"\nsamples = 0\n')
    assert e.value.field == "samples"
    assert "samples" in str(e.value)
