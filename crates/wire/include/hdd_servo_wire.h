/* hdd_servo_wire.h: the hdd-dual-stage wire contract v3, for C and C++.
 *
 * GENERATED from the Rust layouts of crates/wire (wire::bindings::c_header): do not edit.
 * Regenerate with `WIRE_BLESS=1 cargo test -p wire --test bindings`; a test fails while this file is stale.
 * The contract in words, byte for byte: crates/wire/CONTRACT.md.
 *
 * Each message lies in iceoryx2's shared memory exactly as the struct below: naturally
 * aligned, no padding, host byte order (little-endian on every host the project runs
 * on). Open the services with iceoryx2 0.10's C or C++ binding, with the type name,
 * size and alignment given here and the quality of service of CONTRACT.md (the
 * HDD_WIRE_* numbers below).
 */
#ifndef HDD_SERVO_WIRE_H
#define HDD_SERVO_WIRE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
#define HDD_WIRE_STATIC_ASSERT(cond, msg) static_assert(cond, msg)
extern "C" {
#else
#define HDD_WIRE_STATIC_ASSERT(cond, msg) _Static_assert(cond, msg)
#endif

/* the contract version in every type name (`/v3/`) */
#define HDD_WIRE_CONTRACT_VERSION 3u
/* PositionSample.flags: the plant's last sample; answer it, then end */
#define HDD_WIRE_FLAG_LAST 1u
/* PositionSample.flags: the plant waits for command k before tick k+1 */
#define HDD_WIRE_FLAG_LOCKSTEP 2u
/* PositionSample.flags: the tick before held the drive's previous command (or its safe output) instead of the one due */
#define HDD_WIRE_FLAG_HELD 4u
/* Command.flags: release the plant's latched retract (or parked state) */
#define HDD_WIRE_CMD_RESET 1u
/* safe_state: none; the plant applies the commands */
#define HDD_WIRE_SAFE_NONE 0u
/* safe_state: the watchdog tripped; the last command is held */
#define HDD_WIRE_SAFE_HOLD 1u
/* safe_state: the watchdog tripped; 0 V on both amplifiers */
#define HDD_WIRE_SAFE_COAST 2u
/* safe_state: the watchdog tripped; retracting to the parking stop (latched) */
#define HDD_WIRE_SAFE_RETRACT 3u
/* safe_state: parked at the parking stop, 0 V (latched) */
#define HDD_WIRE_SAFE_PARKED 4u
/* PlantTruth.events: the amplifier watchdog tripped */
#define HDD_WIRE_EVENT_WATCHDOG_TRIPPED 1u
/* PlantTruth.events: a command applies again after a trip */
#define HDD_WIRE_EVENT_RECOVERED 2u
/* PlantTruth.events: a retract reached the parking stop */
#define HDD_WIRE_EVENT_PARKED 4u
/* PlantTruth.events: the head hit a crash stop */
#define HDD_WIRE_EVENT_CRASH_STOP 8u
/* PlantTruth.events: a CMD_RESET released a latched retract */
#define HDD_WIRE_EVENT_RESET 16u
/* ServoTelemetry.mode: the paper's proposed control */
#define HDD_WIRE_MODE_PROPOSED 0u
/* ServoTelemetry.mode: the paper's conventional control */
#define HDD_WIRE_MODE_CONVENTIONAL 1u
/* ServoTelemetry.mode: the VCM alone */
#define HDD_WIRE_MODE_VCM_ONLY 2u
/* ServoTelemetry.mode: servo-node's decoupled master-slave law */
#define HDD_WIRE_MODE_DECOUPLED 3u
/* ServoTelemetry.mode: a control law of the user's own */
#define HDD_WIRE_MODE_USER 100u
/* PlantTruth.clock: ticks paced on the wall clock */
#define HDD_WIRE_CLOCK_REALTIME 0u
/* PlantTruth.clock: every command awaited */
#define HDD_WIRE_CLOCK_LOCKSTEP 1u
/* subscriber buffer of the loop (a servo on sample, the plant on command) */
#define HDD_WIRE_LOOP_BUFFER 16u
/* subscriber_max_buffer_size of sample, command, telemetry, truth */
#define HDD_WIRE_RECORDER_BUFFER 4096u
/* subscriber_max_buffer_size of reference, and a servo's buffer on it */
#define HDD_WIRE_REFERENCE_BUFFER 256u
/* max_subscribers of every publish-subscribe service */
#define HDD_WIRE_MAX_SUBSCRIBERS 4u
/* max_nodes of every service */
#define HDD_WIRE_MAX_NODES 16u
/* subscriber_max_borrowed_samples of every publish-subscribe service */
#define HDD_WIRE_SUBSCRIBER_MAX_BORROWED_SAMPLES 2u
/* history_size of every publish-subscribe service */
#define HDD_WIRE_HISTORY_SIZE 0u
/* enable_safe_overflow of every publish-subscribe service (1: true) */
#define HDD_WIRE_SAFE_OVERFLOW 1u
/* max_notifiers of the sample and command event services */
#define HDD_WIRE_EVENT_MAX_NOTIFIERS 4u
/* max_listeners of the sample and command event services */
#define HDD_WIRE_EVENT_MAX_LISTENERS 4u
/* the longest instance name (A-Z a-z 0-9 . _ -) */
#define HDD_WIRE_INSTANCE_MAX_LEN 64u

/* Service names are "hdd-servo/{instance}/{topic}"; node names "{role}.{instance}". */
#define HDD_WIRE_SERVICE_PREFIX "hdd-servo"
#define HDD_WIRE_SERVO_ROLE "servo"
#define HDD_WIRE_PLANT_ROLE "plant"

/* PositionSample: 64 bytes, alignment 8.
 * plant → servo, monitor: the measured head position at tick k (t_k = k·Ts).
 */
#define HDD_WIRE_POSITION_SAMPLE_TYPE_NAME "hdd-dual-stage/wire/v3/PositionSample"
#define HDD_WIRE_POSITION_SAMPLE_TOPIC "sample"
#define HDD_WIRE_POSITION_SAMPLE_MAX_PUBLISHERS 1u
#define HDD_WIRE_POSITION_SAMPLE_SUBSCRIBER_MAX_BUFFER_SIZE 4096u
typedef struct hdd_wire_position_sample {
    /* offset 0, 8 bytes: Tick number k, from 0, one per sample period. */
    uint64_t seq;
    /* offset 8, 8 bytes: Simulated time t_k = k·Ts, s. */
    double t_s;
    /* offset 16, 8 bytes: Measured position y − d + noise, quantized by the ADC, µm. */
    double y_meas_um;
    /* offset 24, 8 bytes: When the plant published this sample, monotonic ns. */
    uint64_t published_ns;
    /*
     * offset 32, 4 bytes: The plant's sample period Ts, ns (the servo refuses a plant
     * whose timing differs from its own).
     */
    uint32_t ts_ns;
    /*
     * offset 36, 4 bytes: The plant's computation delay Td, ns: command k is applied at
     * t_k + Td.
     */
    uint32_t td_ns;
    /* offset 40, 4 bytes: `FLAG_LAST`, `FLAG_LOCKSTEP`, `FLAG_HELD`. */
    uint32_t flags;
    /*
     * offset 44, 4 bytes: The safe output the plant applies at this tick: `SAFE_NONE`
     * while it applies the servo's commands (or holds the last one for fewer than M
     * ticks), `SAFE_HOLD`, `SAFE_COAST`, `SAFE_RETRACT` or `SAFE_PARKED` once its
     * amplifier watchdog has tripped. A servo that sees it leave `SAFE_NONE` knows the
     * drive did not get its commands and resynchronises its estimator.
     */
    uint32_t safe_state;
    /*
     * offset 48, 8 bytes: Drawn at random when the plant starts: a new value is a new
     * plant (its seq starts again from 0), which the servo detects and resynchronises
     * to.
     */
    uint64_t plant_run_id;
    /*
     * offset 56, 4 bytes: The link delay D, whole periods: command k is applied at t_k
     * + Td + D·Ts (0 for the emulated drive; a board behind a network link runs D ≥
     * 1). The servo refuses a plant whose D differs from its own, since its prediction
     * spans Td + D·Ts.
     */
    uint32_t delay_periods;
    /* offset 60, 4 bytes: Always 0 (keeps the layout free of implicit padding). */
    uint32_t reserved;
} hdd_wire_position_sample;
HDD_WIRE_STATIC_ASSERT(sizeof(hdd_wire_position_sample) == 64, "PositionSample is 64 bytes");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_position_sample, seq) == 0, "PositionSample.seq at 0");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_position_sample, t_s) == 8, "PositionSample.t_s at 8");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_position_sample, y_meas_um) == 16, "PositionSample.y_meas_um at 16");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_position_sample, published_ns) == 24, "PositionSample.published_ns at 24");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_position_sample, ts_ns) == 32, "PositionSample.ts_ns at 32");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_position_sample, td_ns) == 36, "PositionSample.td_ns at 36");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_position_sample, flags) == 40, "PositionSample.flags at 40");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_position_sample, safe_state) == 44, "PositionSample.safe_state at 44");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_position_sample, plant_run_id) == 48, "PositionSample.plant_run_id at 48");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_position_sample, delay_periods) == 56, "PositionSample.delay_periods at 56");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_position_sample, reserved) == 60, "PositionSample.reserved at 60");

/* Command: 56 bytes, alignment 8.
 * servo → plant, monitor: the command that answers sample `seq`.
 */
#define HDD_WIRE_COMMAND_TYPE_NAME "hdd-dual-stage/wire/v3/Command"
#define HDD_WIRE_COMMAND_TOPIC "command"
#define HDD_WIRE_COMMAND_MAX_PUBLISHERS 1u
#define HDD_WIRE_COMMAND_SUBSCRIBER_MAX_BUFFER_SIZE 4096u
typedef struct hdd_wire_command {
    /* offset 0, 8 bytes: The sample this command answers. */
    uint64_t seq;
    /* offset 8, 8 bytes: VCM amplifier input, V (after the notch). */
    double u_vcm_v;
    /* offset 16, 8 bytes: PZT amplifier input, V (after the notches). */
    double u_pzt_v;
    /* offset 24, 8 bytes: When the servo had the sample, monotonic ns. */
    uint64_t received_ns;
    /* offset 32, 8 bytes: When the servo sent this command, monotonic ns. */
    uint64_t sent_ns;
    /*
     * offset 40, 8 bytes: Samples the servo left unanswered so far (the seq gaps
     * between the samples it answered: passed over for a newer one, or dropped from its
     * buffer while it was descheduled).
     */
    uint64_t skipped_total;
    /*
     * offset 48, 4 bytes: `CMD_RESET`: release a latched retract (the drive applies
     * commands again).
     */
    uint32_t flags;
    /* offset 52, 4 bytes: Zero. */
    uint32_t reserved;
} hdd_wire_command;
HDD_WIRE_STATIC_ASSERT(sizeof(hdd_wire_command) == 56, "Command is 56 bytes");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_command, seq) == 0, "Command.seq at 0");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_command, u_vcm_v) == 8, "Command.u_vcm_v at 8");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_command, u_pzt_v) == 16, "Command.u_pzt_v at 16");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_command, received_ns) == 24, "Command.received_ns at 24");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_command, sent_ns) == 32, "Command.sent_ns at 32");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_command, skipped_total) == 40, "Command.skipped_total at 40");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_command, flags) == 48, "Command.flags at 48");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_command, reserved) == 52, "Command.reserved at 52");

/* ServoTelemetry: 184 bytes, alignment 8.
 * servo → monitor: what the controller did with sample `seq`.
 */
#define HDD_WIRE_SERVO_TELEMETRY_TYPE_NAME "hdd-dual-stage/wire/v3/ServoTelemetry"
#define HDD_WIRE_SERVO_TELEMETRY_TOPIC "telemetry"
#define HDD_WIRE_SERVO_TELEMETRY_MAX_PUBLISHERS 1u
#define HDD_WIRE_SERVO_TELEMETRY_SUBSCRIBER_MAX_BUFFER_SIZE 4096u
typedef struct hdd_wire_servo_telemetry {
    /* offset 0, 8 bytes: The sample answered. */
    uint64_t seq;
    /* offset 8, 8 bytes: Reference position yr, µm. */
    double yr_um;
    /* offset 16, 8 bytes: Measured position the controller used, µm. */
    double y_meas_um;
    /* offset 24, 8 bytes: Estimated VCM position, µm. */
    double yv_hat_um;
    /* offset 32, 8 bytes: Estimated VCM velocity, µm/s. */
    double vv_hat_um_per_s;
    /* offset 40, 8 bytes: Estimated PZT position, µm. */
    double yp_hat_um;
    /* offset 48, 8 bytes: Estimated PZT velocity, µm/s. */
    double vp_hat_um_per_s;
    /* offset 56, 8 bytes: CNF weight γ (eq. 35). */
    double gamma;
    /*
     * offset 64, 8 bytes: Damping ratio ζ1 of the PTOS linear region in use (eq. 36).
     */
    double zeta1;
    /* offset 72, 8 bytes: VCM law output before the notch, V. */
    double u1_law_v;
    /* offset 80, 8 bytes: PZT law output before the notches, V. */
    double u2_law_v;
    /* offset 88, 8 bytes: VCM command sent, V. */
    double u_vcm_v;
    /* offset 96, 8 bytes: PZT command sent, V. */
    double u_pzt_v;
    /*
     * offset 104, 8 bytes: When the plant published the sample, monotonic ns (copied
     * from it).
     */
    uint64_t sample_published_ns;
    /* offset 112, 8 bytes: When the servo had the sample, monotonic ns. */
    uint64_t received_ns;
    /* offset 120, 8 bytes: When the servo sent the command, monotonic ns. */
    uint64_t sent_ns;
    /*
     * offset 128, 8 bytes: Controller computation time for this sample (seek handling
     * and the law), ns.
     */
    uint64_t compute_ns;
    /*
     * offset 136, 8 bytes: Samples left unanswered so far (the seq gaps between
     * answered samples; the servo never answers a stale sample).
     */
    uint64_t skipped_total;
    /* offset 144, 8 bytes: Seek requests applied so far. */
    uint64_t seeks_applied;
    /*
     * offset 152, 8 bytes: Seek requests refused so far (non-finite target, or the
     * queue was full).
     */
    uint64_t seeks_rejected;
    /*
     * offset 160, 8 bytes: Samples refused at the servo's edge so far (non-finite or
     * out of the drive's range, or from a plant of another timing): they never reach
     * the law, and the estimator coasts over them.
     */
    uint64_t samples_refused_total;
    /*
     * offset 168, 8 bytes: Plant restarts detected so far (a new `plant_run_id`, or seq
     * going back); at each the estimator was re-initialised from the measured position.
     */
    uint64_t plant_restarts_total;
    /*
     * offset 176, 4 bytes: `MODE_PROPOSED`, `MODE_CONVENTIONAL`, `MODE_VCM_ONLY`,
     * `MODE_DECOUPLED` or `MODE_USER`.
     */
    uint32_t mode;
    /*
     * offset 180, 4 bytes: 1 when the head is on track and writes are allowed: |PES|
     * within the write window (±10 % of the track pitch by default) for the last N
     * samples in a row; 0 when writes are inhibited.
     */
    uint32_t on_track;
} hdd_wire_servo_telemetry;
HDD_WIRE_STATIC_ASSERT(sizeof(hdd_wire_servo_telemetry) == 184, "ServoTelemetry is 184 bytes");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, seq) == 0, "ServoTelemetry.seq at 0");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, yr_um) == 8, "ServoTelemetry.yr_um at 8");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, y_meas_um) == 16, "ServoTelemetry.y_meas_um at 16");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, yv_hat_um) == 24, "ServoTelemetry.yv_hat_um at 24");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, vv_hat_um_per_s) == 32, "ServoTelemetry.vv_hat_um_per_s at 32");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, yp_hat_um) == 40, "ServoTelemetry.yp_hat_um at 40");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, vp_hat_um_per_s) == 48, "ServoTelemetry.vp_hat_um_per_s at 48");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, gamma) == 56, "ServoTelemetry.gamma at 56");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, zeta1) == 64, "ServoTelemetry.zeta1 at 64");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, u1_law_v) == 72, "ServoTelemetry.u1_law_v at 72");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, u2_law_v) == 80, "ServoTelemetry.u2_law_v at 80");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, u_vcm_v) == 88, "ServoTelemetry.u_vcm_v at 88");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, u_pzt_v) == 96, "ServoTelemetry.u_pzt_v at 96");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, sample_published_ns) == 104, "ServoTelemetry.sample_published_ns at 104");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, received_ns) == 112, "ServoTelemetry.received_ns at 112");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, sent_ns) == 120, "ServoTelemetry.sent_ns at 120");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, compute_ns) == 128, "ServoTelemetry.compute_ns at 128");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, skipped_total) == 136, "ServoTelemetry.skipped_total at 136");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, seeks_applied) == 144, "ServoTelemetry.seeks_applied at 144");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, seeks_rejected) == 152, "ServoTelemetry.seeks_rejected at 152");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, samples_refused_total) == 160, "ServoTelemetry.samples_refused_total at 160");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, plant_restarts_total) == 168, "ServoTelemetry.plant_restarts_total at 168");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, mode) == 176, "ServoTelemetry.mode at 176");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_servo_telemetry, on_track) == 180, "ServoTelemetry.on_track at 180");

/* PlantTruth: 168 bytes, alignment 8.
 * plant → monitor: what really happened at tick `seq`, which the servo never sees.
 */
#define HDD_WIRE_PLANT_TRUTH_TYPE_NAME "hdd-dual-stage/wire/v3/PlantTruth"
#define HDD_WIRE_PLANT_TRUTH_TOPIC "truth"
#define HDD_WIRE_PLANT_TRUTH_MAX_PUBLISHERS 1u
#define HDD_WIRE_PLANT_TRUTH_SUBSCRIBER_MAX_BUFFER_SIZE 4096u
typedef struct hdd_wire_plant_truth {
    /* offset 0, 8 bytes: Tick number k. */
    uint64_t seq;
    /* offset 8, 8 bytes: Simulated time t_k, s. */
    double t_s;
    /* offset 16, 8 bytes: True head position y = yV + yP at t_k, µm. */
    double y_um;
    /* offset 24, 8 bytes: True VCM position at t_k, µm. */
    double yv_um;
    /* offset 32, 8 bytes: True PZT position at t_k, µm. */
    double yp_um;
    /* offset 40, 8 bytes: Track runout d at t_k, µm. */
    double d_um;
    /* offset 48, 8 bytes: Measured position published in sample k, µm. */
    double y_meas_um;
    /*
     * offset 56, 8 bytes: VCM input applied from t_k + Td on (after clip and DAC), V.
     */
    double u_vcm_applied_v;
    /*
     * offset 64, 8 bytes: PZT input applied from t_k + Td on (after clip and DAC), V.
     */
    double u_pzt_applied_v;
    /*
     * offset 72, 8 bytes: The wall-clock deadline of tick k, monotonic ns (lockstep:
     * the wake-up itself).
     */
    uint64_t deadline_ns;
    /* offset 80, 8 bytes: When the plant woke for tick k, monotonic ns. */
    uint64_t wake_ns;
    /*
     * offset 88, 8 bytes: Wake-up minus deadline, ns, as cyclictest reports it
     * (lockstep: 0).
     */
    int64_t lateness_ns;
    /* offset 96, 8 bytes: When sample k was published, monotonic ns. */
    uint64_t published_ns;
    /*
     * offset 104, 8 bytes: When command k reached the plant, monotonic ns; 0 if it did
     * not by t_k + Td.
     */
    uint64_t command_arrival_ns;
    /*
     * offset 112, 8 bytes: Command arrival minus sample publication, ns; 0 on a miss.
     */
    uint64_t round_trip_ns;
    /* offset 120, 8 bytes: Deadline misses so far, this one included. */
    uint64_t misses_total;
    /*
     * offset 128, 8 bytes: Commands that arrived after their deadline and were dropped,
     * so far.
     */
    uint64_t late_commands_total;
    /*
     * offset 136, 4 bytes: 1 when command k was not there by t_k + Td and the previous
     * command was held.
     */
    uint32_t miss;
    /* offset 140, 4 bytes: `CLOCK_REALTIME` or `CLOCK_LOCKSTEP`. */
    uint32_t clock;
    /* offset 144, 8 bytes: Crash-stop impacts so far, this tick's included. */
    uint64_t crash_stops_total;
    /* offset 152, 8 bytes: Amplifier-watchdog trips so far, this tick's included. */
    uint64_t watchdog_trips_total;
    /*
     * offset 160, 4 bytes: The safe output applied from t_k + Td on (`SAFE_NONE` …
     * `SAFE_PARKED`).
     */
    uint32_t safe_state;
    /*
     * offset 164, 4 bytes: What happened at this tick: a bit set of
     * `EVENT_WATCHDOG_TRIPPED`, `EVENT_RECOVERED`, `EVENT_PARKED`, `EVENT_CRASH_STOP`,
     * `EVENT_RESET`.
     */
    uint32_t events;
} hdd_wire_plant_truth;
HDD_WIRE_STATIC_ASSERT(sizeof(hdd_wire_plant_truth) == 168, "PlantTruth is 168 bytes");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, seq) == 0, "PlantTruth.seq at 0");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, t_s) == 8, "PlantTruth.t_s at 8");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, y_um) == 16, "PlantTruth.y_um at 16");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, yv_um) == 24, "PlantTruth.yv_um at 24");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, yp_um) == 32, "PlantTruth.yp_um at 32");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, d_um) == 40, "PlantTruth.d_um at 40");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, y_meas_um) == 48, "PlantTruth.y_meas_um at 48");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, u_vcm_applied_v) == 56, "PlantTruth.u_vcm_applied_v at 56");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, u_pzt_applied_v) == 64, "PlantTruth.u_pzt_applied_v at 64");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, deadline_ns) == 72, "PlantTruth.deadline_ns at 72");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, wake_ns) == 80, "PlantTruth.wake_ns at 80");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, lateness_ns) == 88, "PlantTruth.lateness_ns at 88");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, published_ns) == 96, "PlantTruth.published_ns at 96");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, command_arrival_ns) == 104, "PlantTruth.command_arrival_ns at 104");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, round_trip_ns) == 112, "PlantTruth.round_trip_ns at 112");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, misses_total) == 120, "PlantTruth.misses_total at 120");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, late_commands_total) == 128, "PlantTruth.late_commands_total at 128");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, miss) == 136, "PlantTruth.miss at 136");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, clock) == 140, "PlantTruth.clock at 140");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, crash_stops_total) == 144, "PlantTruth.crash_stops_total at 144");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, watchdog_trips_total) == 152, "PlantTruth.watchdog_trips_total at 152");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, safe_state) == 160, "PlantTruth.safe_state at 160");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_plant_truth, events) == 164, "PlantTruth.events at 164");

/* SeekRequest: 24 bytes, alignment 8.
 * anyone → servo, monitor: move the head (a seek), or change the track to follow.
 */
#define HDD_WIRE_SEEK_REQUEST_TYPE_NAME "hdd-dual-stage/wire/v3/SeekRequest"
#define HDD_WIRE_SEEK_REQUEST_TOPIC "reference"
#define HDD_WIRE_SEEK_REQUEST_MAX_PUBLISHERS 8u
#define HDD_WIRE_SEEK_REQUEST_SUBSCRIBER_MAX_BUFFER_SIZE 256u
typedef struct hdd_wire_seek_request {
    /*
     * offset 0, 8 bytes: Chosen by the sender; echoed in nothing, for the sender's own
     * records.
     */
    uint64_t request_id;
    /*
     * offset 8, 8 bytes: New absolute reference position yr, µm. Non-finite values are
     * refused.
     */
    double yr_um;
    /*
     * offset 16, 8 bytes: The seek takes effect at the first sample with seq ≥
     * `at_seq` (0: the next sample).
     */
    uint64_t at_seq;
} hdd_wire_seek_request;
HDD_WIRE_STATIC_ASSERT(sizeof(hdd_wire_seek_request) == 24, "SeekRequest is 24 bytes");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_seek_request, request_id) == 0, "SeekRequest.request_id at 0");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_seek_request, yr_um) == 8, "SeekRequest.yr_um at 8");
HDD_WIRE_STATIC_ASSERT(offsetof(hdd_wire_seek_request, at_seq) == 16, "SeekRequest.at_seq at 16");

#ifdef __cplusplus
}
#endif

#endif /* HDD_SERVO_WIRE_H */
