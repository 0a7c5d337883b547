#!/usr/bin/env python3
"""Reads a recording with the reference MCAP reader (PyPI `mcap`) and its protobuf decoder
(`mcap-protobuf-support`), using only the schemas embedded in the file. Prints one JSON
object: messages per topic, and a few decoded fields; exits 1 if any message fails.

    read_mcap.py FILE.mcap
"""
import collections
import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def main():
    counts = collections.Counter()
    out = {"schemas": set(), "first_tick": None, "iterations_with_input": 0, "applied": []}
    with open(sys.argv[1], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, m in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            out["schemas"].add(schema.name)
            if channel.topic == "/plant/states" and out["first_tick"] is None:
                out["first_tick"] = m.first_tick
                assert len(m.qpos) == len(m.time_s) * m.nq, "qpos length"
            elif channel.topic == "/planner/iterations":
                out["iterations_with_input"] += int(len(m.input.qpos) > 0 and len(m.plan.knot_values) > 0)
            elif channel.topic == "/commands/applied":
                out["applied"].append(json.loads(m.command_json))
            elif channel.topic == "/recording" and m.last:
                out["dropped"] = [m.dropped_ticks, m.dropped_records]
    out["schemas"] = sorted(out["schemas"])
    out["counts"] = dict(counts)
    print(json.dumps(out))


if __name__ == "__main__":
    sys.exit(main())
