#!/usr/bin/env python3
"""pd_servo.py: the dual-stage PD of examples/pd-law (its src/lib.rs gives the
equations), as an external servo in Python on iceoryx2's official binding.

    python3 examples/python/pd_servo.py --instance NAME [--controller FILE]
                                        [--release-retract] [--quiet]

It takes servo-node's place against plant-node (crates/wire/CONTRACT.md), with the
Rust example's controller file (default examples/pd-law/pd.toml: its [user_law]
parameters and, where given, [timing], [edge] and [write_gate]), and answers every
sample with the same command as the Rust law to 1e-12 V: the same equations in the same
order, in IEEE 754 doubles. Under the launcher:

    [servo]
    command = ["python3", "{scenario_dir}/pd_servo.py",
               "--instance", "{instance}"]

(examples/python/scenario.toml). Needs Python 3.11 or later (tomllib) with
`pip install iceoryx2==0.10.0 flatbuffers==25.12.19`.
"""

import argparse
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import hdd_servo  # noqa: E402

# The [user_law] parameters and their defaults: examples/pd-law's PARAMETERS.
PARAMETERS = {
    "kp_v_per_um": 0.03,
    "kd_v_s_per_um": 1.8e-5,
    "derivative_cutoff_hz": 2000.0,
    "kp_pzt_v_per_um": 0.3,
    "u_vcm_max_v": 3.0,
    "u_pzt_max_v": 1.0,
}


def clamp(x, lo, hi):
    """f64::clamp: lo below lo, hi above hi, else x."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


class PdLaw:
    """The dual-stage PD: VCM PD with the derivative on the measurement, low-passed;
    PZT proportional on the same error."""

    def __init__(self, timing, user_law):
        unknown = sorted(set(user_law) - set(PARAMETERS))
        if unknown:
            raise ValueError(
                f"`user_law.{unknown[0]}` is not a parameter of pd-law: one of "
                + ", ".join(PARAMETERS)
            )
        ts_s = float(timing["ts_s"])
        nyquist_hz = 0.5 / ts_s
        p = {}
        for name, default in PARAMETERS.items():
            v = float(user_law.get(name, default))
            if name == "derivative_cutoff_hz":
                ok, allowed = 0.0 < v < nyquist_hz, f"in (0, {nyquist_hz}) Hz, below Nyquist"
            else:
                ok, allowed = v >= 0.0, ">= 0"
            if not ok:
                raise ValueError(f"`user_law.{name}` = {v}: must be {allowed}")
            p[name] = v
        self.ts_s = ts_s
        self.td_s = float(timing["td_s"])
        self.delay_periods = int(timing["delay_periods"])
        self.kp = p["kp_v_per_um"]
        self.kd = p["kd_v_s_per_um"]
        self.a = math.exp(-2.0 * math.pi * p["derivative_cutoff_hz"] * ts_s)
        self.kp_pzt = p["kp_pzt_v_per_um"]
        self.u_vcm_max = p["u_vcm_max_v"]
        self.u_pzt_max = p["u_pzt_max_v"]
        self.yr_um = 0.0
        self.y_prev_um = None
        self.dy_um_per_s = 0.0
        self.gap = 0
        self.last = (0.0,) * 8

    def seek(self, yr_um):
        if not math.isfinite(yr_um):
            return False
        self.yr_um = yr_um
        return True

    def reference_um(self):
        return self.yr_um

    def step(self, y):
        e = self.yr_um - y
        if self.y_prev_um is None:
            dy_in = 0.0
        else:
            dy_in = (y - self.y_prev_um) / ((float(self.gap) + 1.0) * self.ts_s)
        a = self.a
        self.dy_um_per_s = a * self.dy_um_per_s + (1.0 - a) * dy_in
        u_vcm = clamp(self.kp * e - self.kd * self.dy_um_per_s, -self.u_vcm_max, self.u_vcm_max)
        u_pzt = clamp(self.kp_pzt * e, -self.u_pzt_max, self.u_pzt_max)
        self.y_prev_um = y
        self.gap = 0
        self.last = (y, self.dy_um_per_s, 0.0, 0.0, 0.0, 0.0, u_vcm, u_pzt)
        return u_vcm, u_pzt

    def telemetry(self):
        # As the Rust law's: the measurement and the filtered derivative as the VCM's
        # "estimates", and the law's outputs.
        return self.last

    def coast(self):
        self.gap += 1

    def resync(self, y_um, v_um_per_s):
        self.y_prev_um, self.dy_um_per_s, self.gap = y_um, v_um_per_s, 0


def main():
    repo = Path(__file__).resolve().parents[2]
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--instance", required=True, help="the iceoryx2 instance name")
    ap.add_argument(
        "--controller",
        default=str(repo / "examples" / "pd-law" / "pd.toml"),
        help="the controller file (default: examples/pd-law/pd.toml)",
    )
    ap.add_argument("--release-retract", action="store_true",
                    help="send CMD_RESET while the drive retracts or is parked")
    ap.add_argument("--quiet", action="store_true", help="no summary line")
    a = ap.parse_args()
    try:
        return hdd_servo.run(PdLaw, a.instance, a.controller, a.release_retract, a.quiet)
    except (ValueError, OSError) as e:
        print(f"pd-servo: {a.controller}: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
