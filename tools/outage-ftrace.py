#!/usr/bin/env python3
"""Who had the servo's CPU during each outage of a real-time run: a run's traces beside
an ftrace of the same run.

Record (root; tracefs mounted at /sys/kernel/tracing, clock `mono` so that its stamps
are the CLOCK_MONOTONIC of the traces):

    cd /sys/kernel/tracing && echo mono > trace_clock && echo 131072 > buffer_size_kb
    echo > set_event
    for e in sched:sched_switch irq_vectors:local_timer_entry irq:irq_handler_entry \
             irq:softirq_entry irq_vectors:call_function_single_entry \
             irq_vectors:reschedule_entry; do echo $e >> set_event; done
    echo > trace; echo 1 > tracing_on
    cargo run --release -p launch            # (or any real-time scenario)
    echo 0 > tracing_on; cp trace /tmp/run.trace

Then:

    tools/outage-ftrace.py runs/default-<stamp> /tmp/run.trace [--cpu 0]

For every outage (4 or more consecutive misses) it takes the servo's silence (its last
command before the outage to its first one after) and lists what the kernel ran on the
servo's CPU (`--cpu`, default 0, the default scenario's) in it: the tasks switched in,
or only interrupts, or nothing at all. A gap in which the guest kernel logged no event
at all is time the hypervisor took (the guest did not run). It ends with the outages
and their time per cause.
"""
import argparse
import bisect
import collections
import csv
import re
import sys


def spans(miss, min_ticks=4):
    out, i, n = [], 0, len(miss)
    while i < n:
        if miss[i]:
            j = i
            while j < n and miss[j]:
                j += 1
            if j - i >= min_ticks:
                out.append((i, j - i))
            i = j
        else:
            i += 1
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run_dir")
    ap.add_argument("trace")
    ap.add_argument("--cpu", type=int, default=0, help="the servo's CPU (default 0)")
    a = ap.parse_args()
    truth = list(csv.DictReader(open(f"{a.run_dir}/truth.csv")))
    tele = {int(r["seq"]): r for r in csv.DictReader(open(f"{a.run_dir}/telemetry.csv"))}
    answered = sorted(tele)
    line = re.compile(r"\s*(.+?)-(\d+)\s+\[(\d+)\]\s+\S+\s+([\d.]+): (\S+): ?(.*)")
    events = []
    for l in open(a.trace):
        m = line.match(l)
        if m and int(m.group(3)) == a.cpu:
            events.append((float(m.group(4)), m.group(5), m.group(6)))
    events.sort()
    stamps = [e[0] for e in events]
    if not events:
        sys.exit(f"no event of cpu {a.cpu} in {a.trace}")
    count, total = collections.Counter(), collections.Counter()
    for start, ticks in spans([r["miss"] != "0" for r in truth]):
        i = bisect.bisect_left(answered, start)
        before = answered[i - 1] if i > 0 else None
        after = answered[i] if i < len(answered) else None
        if before is None or after is None:
            continue
        t0 = int(tele[before]["sent_ns"]) / 1e9
        t1 = int(tele[after]["received_ns"]) / 1e9
        if t0 < stamps[0] or t1 > stamps[-1]:
            continue  # outside the trace's span
        lo = bisect.bisect_right(stamps, t0)
        inside = events[lo:bisect.bisect_left(stamps, t1)]
        # The servo: the task the CPU last switched to before the silence (the nodes
        # all run the launcher's executable, so they share its name, not its pid).
        servo = next(
            (re.search(r"next_pid=(\d+)", d).group(1)
             for _, n, d in reversed(events[:lo]) if n == "sched_switch"),
            None,
        )
        who = set()
        for _, name, detail in inside:
            if name == "sched_switch":
                m = re.search(r"next_comm=(\S+) next_pid=(\d+)", detail)
                if m and m.group(2) != servo:
                    who.add(f"{m.group(1)}")
        if who:
            cause = "another task: " + ", ".join(sorted(who))
        elif inside:
            cause = "interrupts only: " + ", ".join(sorted({e[1] for e in inside}))
        else:
            cause = "no guest event (the hypervisor)"
        count[cause] += 1
        total[cause] += t1 - t0
        print(f"seq {start:7d}: {ticks:4d} ticks, servo silent {1e3 * (t1 - t0):6.2f} ms: {cause}")
    print()
    for cause, n in count.most_common():
        print(f"{n:4d} outages, {1e3 * total[cause]:7.2f} ms: {cause}")


if __name__ == "__main__":
    main()
