#!/usr/bin/env python3
"""Reads a recording with the reference MCAP reader (PyPI `mcap`) and its protobuf decoder
(`mcap-protobuf-support`), using only the schemas embedded in the file (JSON channels are
schemaless). Prints one JSON
object: messages per topic, and a few decoded fields; exits 1 if any message fails.

    read_mcap.py FILE.mcap
"""
import collections
import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def check(ok, what):
    """Fails the read (exit 1) unless `ok`; unlike `assert`, `python -O` keeps it."""
    if not ok:
        sys.exit(f"read_mcap: {what}")


def main():
    counts = collections.Counter()
    out = {"schemas": set(), "first_tick": None, "iterations_with_input": 0, "applied": []}
    factory = DecoderFactory()
    decoders = {}
    with open(sys.argv[1], "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            if channel.id not in decoders:
                if channel.message_encoding == "json":
                    decoders[channel.id] = lambda data: json.loads(data)
                else:
                    decoders[channel.id] = factory.decoder_for(channel.message_encoding, schema)
                    check(decoders[channel.id] is not None, f"no decoder for {channel.topic}")
            m = decoders[channel.id](message.data)
            counts[channel.topic] += 1
            if schema is not None:
                out["schemas"].add(schema.name)
            if channel.topic == "/scene":
                out["scene_entities"] = sorted(e.id for e in m.entities)
            if channel.topic == "/plant/states" and out["first_tick"] is None:
                out["first_tick"] = m.first_tick
                check(len(m.qpos) == len(m.time_s) * m.nq, "qpos length")
            elif channel.topic == "/planner/iterations":
                out["iterations_with_input"] += int(len(m.input.qpos) > 0 and len(m.plan.knot_values) > 0)
            elif channel.topic == "/commands/applied":
                out["applied"].append(json.loads(m.command_json))
            elif channel.topic == "/recording" and m.last:
                out["dropped"] = [m.dropped_ticks, m.dropped_records]
    with open(sys.argv[1], "rb") as f:
        summary = make_reader(f).get_summary()
        out["channels"] = sorted(c.topic for c in summary.channels.values())
    out["schemas"] = sorted(out["schemas"])
    out["counts"] = dict(counts)
    print(json.dumps(out))


if __name__ == "__main__":
    sys.exit(main())
