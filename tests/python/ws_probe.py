#!/usr/bin/env python3
"""A plain WebSocket client speaking the Foxglove WebSocket protocol (subprotocol foxglove.sdk.v1, the same as
foxglove.websocket.v1 under its new name) to the live view
of `singulate run --viewer`, as Foxglove or Lichtblick would (tests/daemon/viewer.rs runs it).

Connects, reads serverInfo and the channel advertisements, subscribes to /scene and the
plots, decodes a scene update with the protobuf schema the server advertised, then gets
the parameters, sets one, and sets one out of range. Prints one JSON object; exits 1 with
the failed check on stderr.

    ws_probe.py ws://127.0.0.1:8765
"""
import asyncio
import base64
import json
import struct
import sys

import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory


class Failed(Exception):
    pass


def scene_class(ch):
    fds = descriptor_pb2.FileDescriptorSet()
    fds.ParseFromString(base64.b64decode(ch["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(ch["schemaName"]))


async def recv_json(ws, op, timeout=10.0, pred=lambda m: True):
    """The next JSON message with this op (binary ones are skipped)."""
    async def loop():
        while True:
            m = await ws.recv()
            if isinstance(m, str):
                j = json.loads(m)
                if j.get("op") == op and pred(j):
                    return j
    try:
        return await asyncio.wait_for(loop(), timeout)
    except asyncio.TimeoutError:
        raise Failed(f"no `{op}` message within {timeout} s")


async def probe(url):
    out = {}
    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
        info = await recv_json(ws, "serverInfo")
        out["capabilities"] = info.get("capabilities", [])
        channels = {}
        while not {"/scene", "/plots/planner", "/plots/plant"} <= set(channels):
            adv = await recv_json(ws, "advertise")
            for ch in adv["channels"]:
                channels[ch["topic"]] = ch
        out["topics"] = sorted(channels)
        subs = {1: "/scene", 2: "/plots/planner", 3: "/plots/plant"}
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": k, "channelId": channels[t]["id"]} for k, t in subs.items()]}))
        Scene = scene_class(channels["/scene"])
        got = {}
        async def collect():
            while len(got) < len(subs):
                m = await ws.recv()
                if isinstance(m, bytes) and m[0] == 1:  # messageData
                    sub, _t = struct.unpack_from("<IQ", m, 1)
                    got.setdefault(subs[sub], m[13:])
        try:
            await asyncio.wait_for(collect(), 20.0)
        except asyncio.TimeoutError:
            raise Failed(f"messages received only on {sorted(got)}")
        scene = Scene()
        scene.ParseFromString(got["/scene"])
        ids = [e.id for e in scene.entities]
        cell = next(e for e in scene.entities if e.id == "cell")
        out["scene"] = {"entities": ids, "cubes": len(cell.cubes), "cylinders": len(cell.cylinders),
                        "spheres": len(cell.spheres)}
        plot = json.loads(got["/plots/planner"])
        out["plot_keys"] = sorted(plot)
        out["terms"] = sorted(plot["terms"])
        out["plant_keys"] = sorted(json.loads(got["/plots/plant"]))
        await ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": list(subs)}))

        # Parameters: all, then one set, then one refused.
        await ws.send(json.dumps({"op": "getParameters", "parameterNames": [], "id": "all"}))
        vals = await recv_json(ws, "parameterValues", pred=lambda j: j.get("id") == "all")
        names = {p["name"]: p.get("value") for p in vals["parameters"]}
        out["parameters"] = len(names)
        out["rollouts_before"] = names.get("planner.rollouts")
        await ws.send(json.dumps({"op": "setParameters", "id": "ok",
                                  "parameters": [{"name": "cost.terminal_scale", "value": 2.5}]}))
        ok = await recv_json(ws, "parameterValues", pred=lambda j: j.get("id") == "ok")
        out["set_ok"] = {p["name"]: p.get("value") for p in ok["parameters"]}
        await ws.send(json.dumps({"op": "setParameters", "id": "bad",
                                  "parameters": [{"name": "planner.rollouts", "value": -5}]}))
        status = await recv_json(ws, "status", pred=lambda j: "refused" in j.get("message", ""))
        out["refused"] = {"level": status["level"], "message": status["message"]}
        bad = await recv_json(ws, "parameterValues", pred=lambda j: j.get("id") == "bad")
        out["after_refusal"] = {p["name"]: p.get("value") for p in bad["parameters"]}
    return out


def main():
    try:
        out = asyncio.run(probe(sys.argv[1]))
    except Failed as e:
        print(f"ws_probe: {e}", file=sys.stderr)
        return 1
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
