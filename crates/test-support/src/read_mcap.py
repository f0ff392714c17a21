# Reads an MCAP file written by `monitor record --mcap` with PyPI's `mcap` reader, as a
# user would, decoding each frame through the record layout its schema gives, and
# prints what it found as JSON (see test_support::python::read_mcap).
#
# usage: python read_mcap.py FILE SEQ
import json
import struct
import sys

from mcap.reader import make_reader

CODES = {"<u8": "Q", "<i8": "q", "<u4": "I", "<f8": "d"}
path, probe = sys.argv[1], int(sys.argv[2])
out = {"channels": {}, "metadata": {}}
stamps = []
with open(path, "rb") as f:
    reader = make_reader(f)
    for schema, channel, message in reader.iter_messages(log_time_order=False):
        c = out["channels"].setdefault(channel.topic, {
            "encoding": channel.message_encoding,
            "schema": schema.name,
            "schema_encoding": schema.encoding,
            "messages": 0,
            "max_per_message": 0,
            "seqs": [],
            "probe": None,
        })
        c["messages"] += 1
        if channel.message_encoding == "hdd-packed-le":
            layout = json.loads(schema.data)
            fmt = "<" + "".join(CODES[x["dtype"]] for x in layout["fields"])
            assert struct.calcsize(fmt) == layout["record_size"], layout
            assert len(message.data) % layout["record_size"] == 0, channel.topic
            names = [x["name"] for x in layout["fields"]]
            recs = [dict(zip(names, r)) for r in struct.iter_unpack(fmt, message.data)]
            c["max_per_message"] = max(c["max_per_message"], len(recs))
            c["seqs"] += [r["seq"] for r in recs]
            c["probe"] = c["probe"] or next((r for r in recs if r["seq"] == probe), None)
            stamps.append((message.log_time, recs[0]["seq"]))
        else:
            obj = json.loads(message.data)
            c["seqs"].append(obj["seq"] if "seq" in obj else obj["request_id"])
            if "seq" in obj:
                stamps.append((message.log_time, obj["seq"]))
                if obj["seq"] == probe:
                    c["probe"] = obj
    for m in reader.iter_metadata():
        out["metadata"][m.name] = dict(m.metadata)
ts_ns = int(out["metadata"]["run"]["ts_ns"])
out["log_time_is_tick_time"] = all(t == s * ts_ns for t, s in stamps)
# Floats as text that reads back to the same bits (repr), so that Rust compares bits.
print(json.dumps(out, allow_nan=True))
