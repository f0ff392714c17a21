"""The hdd-dual-stage wire contract v3: ctypes structures and constants.

GENERATED from the Rust layouts of crates/wire (wire::bindings::python_module): do not edit.
Regenerate with `WIRE_BLESS=1 cargo test -p wire --test bindings`; a test fails while this file is stale.
The contract in words, byte for byte: crates/wire/CONTRACT.md.

Each class is a ctypes.Structure with the Rust message's fields, sizes and offsets, and
the type_name() that iceoryx2's Python binding (PyPI iceoryx2 0.10.0) compares with the
Rust type's: pass the class to node.service_builder(name).publish_subscribe(cls), with
the quality of service of CONTRACT.md (the numbers below).
"""

import ctypes

# the contract version in every type name (`/v3/`)
CONTRACT_VERSION = 3
# PositionSample.flags: the plant's last sample; answer it, then end
FLAG_LAST = 1
# PositionSample.flags: the plant waits for command k before tick k+1
FLAG_LOCKSTEP = 2
# PositionSample.flags: the tick before held the drive's previous command (or its safe
# output) instead of the one due
FLAG_HELD = 4
# Command.flags: release the plant's latched retract (or parked state)
CMD_RESET = 1
# safe_state: none; the plant applies the commands
SAFE_NONE = 0
# safe_state: the watchdog tripped; the last command is held
SAFE_HOLD = 1
# safe_state: the watchdog tripped; 0 V on both amplifiers
SAFE_COAST = 2
# safe_state: the watchdog tripped; retracting to the parking stop (latched)
SAFE_RETRACT = 3
# safe_state: parked at the parking stop, 0 V (latched)
SAFE_PARKED = 4
# PlantTruth.events: the amplifier watchdog tripped
EVENT_WATCHDOG_TRIPPED = 1
# PlantTruth.events: a command applies again after a trip
EVENT_RECOVERED = 2
# PlantTruth.events: a retract reached the parking stop
EVENT_PARKED = 4
# PlantTruth.events: the head hit a crash stop
EVENT_CRASH_STOP = 8
# PlantTruth.events: a CMD_RESET released a latched retract
EVENT_RESET = 16
# ServoTelemetry.mode: the paper's proposed control
MODE_PROPOSED = 0
# ServoTelemetry.mode: the paper's conventional control
MODE_CONVENTIONAL = 1
# ServoTelemetry.mode: the VCM alone
MODE_VCM_ONLY = 2
# ServoTelemetry.mode: servo-node's decoupled master-slave law
MODE_DECOUPLED = 3
# ServoTelemetry.mode: a control law of the user's own
MODE_USER = 100
# PlantTruth.clock: ticks paced on the wall clock
CLOCK_REALTIME = 0
# PlantTruth.clock: every command awaited
CLOCK_LOCKSTEP = 1
# subscriber buffer of the loop (a servo on sample, the plant on command)
LOOP_BUFFER = 16
# subscriber_max_buffer_size of sample, command, telemetry, truth
RECORDER_BUFFER = 4096
# subscriber_max_buffer_size of reference, and a servo's buffer on it
REFERENCE_BUFFER = 256
# max_subscribers of every publish-subscribe service
MAX_SUBSCRIBERS = 4
# max_nodes of every service
MAX_NODES = 16
# subscriber_max_borrowed_samples of every publish-subscribe service
SUBSCRIBER_MAX_BORROWED_SAMPLES = 2
# history_size of every publish-subscribe service
HISTORY_SIZE = 0
# enable_safe_overflow of every publish-subscribe service (1: true)
SAFE_OVERFLOW = 1
# max_notifiers of the sample and command event services
EVENT_MAX_NOTIFIERS = 4
# max_listeners of the sample and command event services
EVENT_MAX_LISTENERS = 4
# the longest instance name (A-Z a-z 0-9 . _ -)
INSTANCE_MAX_LEN = 64

# Service names are "hdd-servo/{instance}/{topic}".
SERVICE_PREFIX = "hdd-servo"
# Node names are "{role}.{instance}": a servo's role is "servo".
SERVO_ROLE = "servo"
PLANT_ROLE = "plant"


def service_name(instance: str, topic: str) -> str:
    """The service of `topic` on `instance`: hdd-servo/{instance}/{topic}."""
    return f"{SERVICE_PREFIX}/{instance}/{topic}"


def node_name(role: str, instance: str) -> str:
    """The iceoryx2 node name of `role` on `instance`: {role}.{instance}."""
    return f"{role}.{instance}"


class PositionSample(ctypes.Structure):
    """plant → servo, monitor: the measured head position at tick k (t_k = k·Ts).

    64 bytes, alignment 8.
    """

    _fields_ = [
        # offset 0, 8 bytes: Tick number k, from 0, one per sample period.
        ("seq", ctypes.c_uint64),
        # offset 8, 8 bytes: Simulated time t_k = k·Ts, s.
        ("t_s", ctypes.c_double),
        # offset 16, 8 bytes: Measured position y − d + noise, quantized by the ADC,
        # µm.
        ("y_meas_um", ctypes.c_double),
        # offset 24, 8 bytes: When the plant published this sample, monotonic ns.
        ("published_ns", ctypes.c_uint64),
        # offset 32, 4 bytes: The plant's sample period Ts, ns (the servo refuses a
        # plant whose timing differs from its own).
        ("ts_ns", ctypes.c_uint32),
        # offset 36, 4 bytes: The plant's computation delay Td, ns: command k is applied
        # at t_k + Td.
        ("td_ns", ctypes.c_uint32),
        # offset 40, 4 bytes: `FLAG_LAST`, `FLAG_LOCKSTEP`, `FLAG_HELD`.
        ("flags", ctypes.c_uint32),
        # offset 44, 4 bytes: The safe output the plant applies at this tick:
        # `SAFE_NONE` while it applies the servo's commands (or holds the last one for
        # fewer than M ticks), `SAFE_HOLD`, `SAFE_COAST`, `SAFE_RETRACT` or
        # `SAFE_PARKED` once its amplifier watchdog has tripped. A servo that sees it
        # leave `SAFE_NONE` knows the drive did not get its commands and resynchronises
        # its estimator.
        ("safe_state", ctypes.c_uint32),
        # offset 48, 8 bytes: Drawn at random when the plant starts: a new value is a
        # new plant (its seq starts again from 0), which the servo detects and
        # resynchronises to.
        ("plant_run_id", ctypes.c_uint64),
        # offset 56, 4 bytes: The link delay D, whole periods: command k is applied at
        # t_k + Td + D·Ts (0 for the emulated drive; a board behind a network link runs
        # D ≥ 1). The servo refuses a plant whose D differs from its own, since its
        # prediction spans Td + D·Ts.
        ("delay_periods", ctypes.c_uint32),
        # offset 60, 4 bytes: Always 0 (keeps the layout free of implicit padding).
        ("reserved", ctypes.c_uint32),
    ]
    TOPIC = "sample"
    TYPE_NAME = "hdd-dual-stage/wire/v3/PositionSample"
    SIZE = 64
    # The fields in order for struct.pack_into/unpack_from (no padding).
    STRUCT_FORMAT = "<QddQIIIIQII"
    ALIGNMENT = 8
    MAX_PUBLISHERS = 1
    SUBSCRIBER_MAX_BUFFER_SIZE = 4096

    @staticmethod
    def type_name() -> str:
        return "hdd-dual-stage/wire/v3/PositionSample"


class Command(ctypes.Structure):
    """servo → plant, monitor: the command that answers sample `seq`.

    56 bytes, alignment 8.
    """

    _fields_ = [
        # offset 0, 8 bytes: The sample this command answers.
        ("seq", ctypes.c_uint64),
        # offset 8, 8 bytes: VCM amplifier input, V (after the notch).
        ("u_vcm_v", ctypes.c_double),
        # offset 16, 8 bytes: PZT amplifier input, V (after the notches).
        ("u_pzt_v", ctypes.c_double),
        # offset 24, 8 bytes: When the servo had the sample, monotonic ns.
        ("received_ns", ctypes.c_uint64),
        # offset 32, 8 bytes: When the servo sent this command, monotonic ns.
        ("sent_ns", ctypes.c_uint64),
        # offset 40, 8 bytes: Samples the servo left unanswered so far (the seq gaps
        # between the samples it answered: passed over for a newer one, or dropped from
        # its buffer while it was descheduled).
        ("skipped_total", ctypes.c_uint64),
        # offset 48, 4 bytes: `CMD_RESET`: release a latched retract (the drive applies
        # commands again).
        ("flags", ctypes.c_uint32),
        # offset 52, 4 bytes: Zero.
        ("reserved", ctypes.c_uint32),
    ]
    TOPIC = "command"
    TYPE_NAME = "hdd-dual-stage/wire/v3/Command"
    SIZE = 56
    # The fields in order for struct.pack_into/unpack_from (no padding).
    STRUCT_FORMAT = "<QddQQQII"
    ALIGNMENT = 8
    MAX_PUBLISHERS = 1
    SUBSCRIBER_MAX_BUFFER_SIZE = 4096

    @staticmethod
    def type_name() -> str:
        return "hdd-dual-stage/wire/v3/Command"


class ServoTelemetry(ctypes.Structure):
    """servo → monitor: what the controller did with sample `seq`.

    184 bytes, alignment 8.
    """

    _fields_ = [
        # offset 0, 8 bytes: The sample answered.
        ("seq", ctypes.c_uint64),
        # offset 8, 8 bytes: Reference position yr, µm.
        ("yr_um", ctypes.c_double),
        # offset 16, 8 bytes: Measured position the controller used, µm.
        ("y_meas_um", ctypes.c_double),
        # offset 24, 8 bytes: Estimated VCM position, µm.
        ("yv_hat_um", ctypes.c_double),
        # offset 32, 8 bytes: Estimated VCM velocity, µm/s.
        ("vv_hat_um_per_s", ctypes.c_double),
        # offset 40, 8 bytes: Estimated PZT position, µm.
        ("yp_hat_um", ctypes.c_double),
        # offset 48, 8 bytes: Estimated PZT velocity, µm/s.
        ("vp_hat_um_per_s", ctypes.c_double),
        # offset 56, 8 bytes: CNF weight γ (eq. 35).
        ("gamma", ctypes.c_double),
        # offset 64, 8 bytes: Damping ratio ζ1 of the PTOS linear region in use (eq.
        # 36).
        ("zeta1", ctypes.c_double),
        # offset 72, 8 bytes: VCM law output before the notch, V.
        ("u1_law_v", ctypes.c_double),
        # offset 80, 8 bytes: PZT law output before the notches, V.
        ("u2_law_v", ctypes.c_double),
        # offset 88, 8 bytes: VCM command sent, V.
        ("u_vcm_v", ctypes.c_double),
        # offset 96, 8 bytes: PZT command sent, V.
        ("u_pzt_v", ctypes.c_double),
        # offset 104, 8 bytes: When the plant published the sample, monotonic ns (copied
        # from it).
        ("sample_published_ns", ctypes.c_uint64),
        # offset 112, 8 bytes: When the servo had the sample, monotonic ns.
        ("received_ns", ctypes.c_uint64),
        # offset 120, 8 bytes: When the servo sent the command, monotonic ns.
        ("sent_ns", ctypes.c_uint64),
        # offset 128, 8 bytes: Controller computation time for this sample (seek
        # handling and the law), ns.
        ("compute_ns", ctypes.c_uint64),
        # offset 136, 8 bytes: Samples left unanswered so far (the seq gaps between
        # answered samples; the servo never answers a stale sample).
        ("skipped_total", ctypes.c_uint64),
        # offset 144, 8 bytes: Seek requests applied so far.
        ("seeks_applied", ctypes.c_uint64),
        # offset 152, 8 bytes: Seek requests refused so far (non-finite target, or the
        # queue was full).
        ("seeks_rejected", ctypes.c_uint64),
        # offset 160, 8 bytes: Samples refused at the servo's edge so far (non-finite or
        # out of the drive's range, or from a plant of another timing): they never reach
        # the law, and the estimator coasts over them.
        ("samples_refused_total", ctypes.c_uint64),
        # offset 168, 8 bytes: Plant restarts detected so far (a new `plant_run_id`, or
        # seq going back); at each the estimator was re-initialised from the measured
        # position.
        ("plant_restarts_total", ctypes.c_uint64),
        # offset 176, 4 bytes: `MODE_PROPOSED`, `MODE_CONVENTIONAL`, `MODE_VCM_ONLY`,
        # `MODE_DECOUPLED` or `MODE_USER`.
        ("mode", ctypes.c_uint32),
        # offset 180, 4 bytes: 1 when the head is on track and writes are allowed: |PES|
        # within the write window (±10 % of the track pitch by default) for the last N
        # samples in a row; 0 when writes are inhibited.
        ("on_track", ctypes.c_uint32),
    ]
    TOPIC = "telemetry"
    TYPE_NAME = "hdd-dual-stage/wire/v3/ServoTelemetry"
    SIZE = 184
    # The fields in order for struct.pack_into/unpack_from (no padding).
    STRUCT_FORMAT = "<QddddddddddddQQQQQQQQQII"
    ALIGNMENT = 8
    MAX_PUBLISHERS = 1
    SUBSCRIBER_MAX_BUFFER_SIZE = 4096

    @staticmethod
    def type_name() -> str:
        return "hdd-dual-stage/wire/v3/ServoTelemetry"


class PlantTruth(ctypes.Structure):
    """plant → monitor: what really happened at tick `seq`, which the servo never sees.

    168 bytes, alignment 8.
    """

    _fields_ = [
        # offset 0, 8 bytes: Tick number k.
        ("seq", ctypes.c_uint64),
        # offset 8, 8 bytes: Simulated time t_k, s.
        ("t_s", ctypes.c_double),
        # offset 16, 8 bytes: True head position y = yV + yP at t_k, µm.
        ("y_um", ctypes.c_double),
        # offset 24, 8 bytes: True VCM position at t_k, µm.
        ("yv_um", ctypes.c_double),
        # offset 32, 8 bytes: True PZT position at t_k, µm.
        ("yp_um", ctypes.c_double),
        # offset 40, 8 bytes: Track runout d at t_k, µm.
        ("d_um", ctypes.c_double),
        # offset 48, 8 bytes: Measured position published in sample k, µm.
        ("y_meas_um", ctypes.c_double),
        # offset 56, 8 bytes: VCM input applied from t_k + Td on (after clip and DAC),
        # V.
        ("u_vcm_applied_v", ctypes.c_double),
        # offset 64, 8 bytes: PZT input applied from t_k + Td on (after clip and DAC),
        # V.
        ("u_pzt_applied_v", ctypes.c_double),
        # offset 72, 8 bytes: The wall-clock deadline of tick k, monotonic ns (lockstep:
        # the wake-up itself).
        ("deadline_ns", ctypes.c_uint64),
        # offset 80, 8 bytes: When the plant woke for tick k, monotonic ns.
        ("wake_ns", ctypes.c_uint64),
        # offset 88, 8 bytes: Wake-up minus deadline, ns, as cyclictest reports it
        # (lockstep: 0).
        ("lateness_ns", ctypes.c_int64),
        # offset 96, 8 bytes: When sample k was published, monotonic ns.
        ("published_ns", ctypes.c_uint64),
        # offset 104, 8 bytes: When command k reached the plant, monotonic ns; 0 if it
        # did not by t_k + Td.
        ("command_arrival_ns", ctypes.c_uint64),
        # offset 112, 8 bytes: Command arrival minus sample publication, ns; 0 on a
        # miss.
        ("round_trip_ns", ctypes.c_uint64),
        # offset 120, 8 bytes: Deadline misses so far, this one included.
        ("misses_total", ctypes.c_uint64),
        # offset 128, 8 bytes: Commands that arrived after their deadline and were
        # dropped, so far.
        ("late_commands_total", ctypes.c_uint64),
        # offset 136, 4 bytes: 1 when command k was not there by t_k + Td and the
        # previous command was held.
        ("miss", ctypes.c_uint32),
        # offset 140, 4 bytes: `CLOCK_REALTIME` or `CLOCK_LOCKSTEP`.
        ("clock", ctypes.c_uint32),
        # offset 144, 8 bytes: Crash-stop impacts so far, this tick's included.
        ("crash_stops_total", ctypes.c_uint64),
        # offset 152, 8 bytes: Amplifier-watchdog trips so far, this tick's included.
        ("watchdog_trips_total", ctypes.c_uint64),
        # offset 160, 4 bytes: The safe output applied from t_k + Td on (`SAFE_NONE` …
        # `SAFE_PARKED`).
        ("safe_state", ctypes.c_uint32),
        # offset 164, 4 bytes: What happened at this tick: a bit set of
        # `EVENT_WATCHDOG_TRIPPED`, `EVENT_RECOVERED`, `EVENT_PARKED`,
        # `EVENT_CRASH_STOP`, `EVENT_RESET`.
        ("events", ctypes.c_uint32),
    ]
    TOPIC = "truth"
    TYPE_NAME = "hdd-dual-stage/wire/v3/PlantTruth"
    SIZE = 168
    # The fields in order for struct.pack_into/unpack_from (no padding).
    STRUCT_FORMAT = "<QddddddddQQqQQQQQIIQQII"
    ALIGNMENT = 8
    MAX_PUBLISHERS = 1
    SUBSCRIBER_MAX_BUFFER_SIZE = 4096

    @staticmethod
    def type_name() -> str:
        return "hdd-dual-stage/wire/v3/PlantTruth"


class SeekRequest(ctypes.Structure):
    """anyone → servo, monitor: move the head (a seek), or change the track to follow.

    24 bytes, alignment 8.
    """

    _fields_ = [
        # offset 0, 8 bytes: Chosen by the sender; echoed in nothing, for the sender's
        # own records.
        ("request_id", ctypes.c_uint64),
        # offset 8, 8 bytes: New absolute reference position yr, µm. Non-finite values
        # are refused.
        ("yr_um", ctypes.c_double),
        # offset 16, 8 bytes: The seek takes effect at the first sample with seq ≥
        # `at_seq` (0: the next sample).
        ("at_seq", ctypes.c_uint64),
    ]
    TOPIC = "reference"
    TYPE_NAME = "hdd-dual-stage/wire/v3/SeekRequest"
    SIZE = 24
    # The fields in order for struct.pack_into/unpack_from (no padding).
    STRUCT_FORMAT = "<QdQ"
    ALIGNMENT = 8
    MAX_PUBLISHERS = 8
    SUBSCRIBER_MAX_BUFFER_SIZE = 256

    @staticmethod
    def type_name() -> str:
        return "hdd-dual-stage/wire/v3/SeekRequest"


MESSAGES = (PositionSample, Command, ServoTelemetry, PlantTruth, SeekRequest)
