#!/usr/bin/env python3
"""A new user's checks of the daemon with the eclipse-zenoh Python client and the singulate_client
package, which decodes the published messages (tests/daemon/strict.rs and tests/daemon/tls.rs
run it; it is not a test runner of its own).

    probe.py strict --connect tcp/127.0.0.1:17468 --prefix P
        against a daemon with zenoh.encoding=json: JSON replies from every queryable, unknown
        fields refused with the field named (params and commands), an unknown key apart from
        a key that cannot change live, a request that would do nothing refused.
    probe.py tls --connect tls/localhost:17492 --prefix P --ca CA [--cert NAME --key NAME]
        a TLS client presenting NAME.pem/NAME.key: prints whether it was answered; with
        --goal-id it also sends a goal and reports whether the daemon applied it.

Prints one JSON object; exits 1 with the failed check named on stderr.
"""
import argparse
import json
import sys
import time
from pathlib import Path

import zenoh

try:
    from singulate_client import decode_sample
except ImportError:  # not installed: this checkout's package
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "clients" / "python"))
    from singulate_client import decode_sample

JSON = zenoh.Encoding.APPLICATION_JSON


class Failed(Exception):
    pass


def check(cond, what):
    if not cond:
        raise Failed(what)


def session(a, mode="peer"):
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("connect/endpoints", json.dumps([a.connect]))
    c.insert_json5("scouting/multicast/enabled", "false")
    if a.ca:
        c.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(a.ca))
    if a.cert:
        c.insert_json5("transport/link/tls/enable_mtls", "true")
        c.insert_json5("transport/link/tls/connect_certificate", json.dumps(a.cert))
        c.insert_json5("transport/link/tls/connect_private_key", json.dumps(a.key))
    return zenoh.open(c)


def ask(s, key, body=None):
    """One query; (encoding, decoded JSON) of the first reply."""
    kw = {"timeout": 5.0}
    if body is not None:
        kw.update(payload=json.dumps(body), encoding=JSON)
    for r in s.get(key, **kw):
        check(r.ok is not None, f"{key}: error reply {r.err}")
        enc = str(r.ok.encoding)
        try:
            return enc, json.loads(r.ok.payload.to_bytes())
        except ValueError:
            raise Failed(f"{key}: reply is not JSON ({enc})")
    raise Failed(f"{key}: no reply")


def wait(items, pred, timeout, what):
    t0 = time.time()
    seen = 0
    while time.time() - t0 < timeout:
        while seen < len(items):
            v = items[seen]
            seen += 1
            if pred(v):
                return v
        time.sleep(0.01)
    raise Failed(f"timed out waiting for {what}")


def strict(a):
    s = session(a)
    p = a.prefix
    errors, states = [], []
    s.declare_subscriber(f"{p}/errors", lambda m: errors.append(decode_sample("errors", m)))
    s.declare_subscriber(f"{p}/state", lambda m: states.append(m))
    first = wait(states, lambda m: True, 15.0, "a state")
    check(str(first.encoding).startswith("application/json"), f"state encoding {first.encoding}")
    out = {}
    # Every queryable answers JSON to a query with no body.
    for q in ("status", "params"):
        enc, v = ask(s, f"{p}/{q}")
        check(enc.startswith("application/json"), f"{q} reply encoding {enc}")
        out[q] = "json"
    # A body in a shape the API does not have: refused, field named, fields listed.
    _, r = ask(s, f"{p}/params", {"planner.rollouts": -5})
    check(r.get("ok") is False, f"unknown field answered {r}")
    check("planner.rollouts" in r["reason"] and "`set`" in r["reason"], r["reason"])
    out["unknown_field"] = r["reason"]
    # Unknown key, then a key that exists but cannot change live.
    _, r = ask(s, f"{p}/params", {"set": ["no.such.key=1"]})
    check(r.get("ok") is False and "unknown key `no.such.key`" in r["reason"], r.get("reason"))
    out["unknown_key"] = r["reason"]
    _, r = ask(s, f"{p}/params", {"set": ["scene.box_size_m=0.2"]})
    reason = r.get("reason", "")
    check(r.get("ok") is False and "cannot be changed live" in reason and "unknown" not in reason, reason)
    out["not_live"] = reason
    # An out-of-range value is refused and names the key; a valid one is set and read back.
    _, r = ask(s, f"{p}/params", {"set": ["planner.rollouts=-5"]})
    check(r.get("ok") is False and "planner.rollouts" in r.get("reason", ""), r)
    _, r = ask(s, f"{p}/params", {"set": ["cost.terminal_scale=3.5"]})
    check(r.get("ok") is True, f"a valid set refused: {r}")
    _, r = ask(s, f"{p}/params", {"key": "cost.terminal_scale"})
    check("3.5" in r.get("values_toml", ""), f"read back {r}")
    # A request that would get and set at once is refused rather than half done.
    _, r = ask(s, f"{p}/params", {"key": "planner.rollouts", "set": ["planner.rollouts=21"]})
    check(r.get("ok") is False, f"get-and-set answered {r}")
    _, r = ask(s, f"{p}/params", {"key": "planner.rollouts"})
    check(r.get("values_toml") == "planner.rollouts = 13", f"the refused set was applied: {r}")
    # A command with an unknown field: an error on `errors` naming it and listing the fields.
    s.put(f"{p}/cmd/goal", json.dumps({"pos": [0, 0.3, 0.9], "speed": 1}), encoding=JSON)
    e = wait(errors, lambda e: "speed" in e.get("reason", ""), 5.0, "the error naming `speed`")
    check("`pos`" in e["reason"], e["reason"])
    out["unknown_command_field"] = e["reason"]
    # And a valid command after it is applied: the daemon kept going.
    s.put(f"{p}/cmd/goal", json.dumps({"id": 4242, "pos": [0.0, 0.3, 0.95]}), encoding=JSON)
    wait(states, lambda m: decode_sample("state", m)["last_cmd_id"] == 4242, 5.0,
         "the valid goal applied")
    out["valid_after"] = True
    s.close()
    return out


def tls(a):
    try:
        s = session(a, mode="client")
    except Exception as e:  # zenoh.ZError: the handshake was refused
        return {"connected": False, "answered": False, "error": str(e).splitlines()[0]}
    out = {"connected": True, "answered": False}
    try:
        for r in s.get(f"{a.prefix}/status", timeout=3.0):
            out["answered"] = r.ok is not None
        if a.goal_id:
            states = []
            s.declare_subscriber(f"{a.prefix}/state", lambda m: states.append(m))
            wait(states, lambda m: True, 10.0, "a state")
            s.put(f"{a.prefix}/cmd/goal", json.dumps({"id": a.goal_id, "pos": [0.0, 0.26, 0.95]}),
                  encoding=JSON)
            t0 = time.time()
            applied = False
            while time.time() - t0 < 2.0 and not applied:
                for m in list(states):
                    applied |= decode_sample("state", m)["last_cmd_id"] == a.goal_id
                time.sleep(0.02)
            out["goal_applied"] = applied
    finally:
        s.close()
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=["strict", "tls"])
    ap.add_argument("--connect", required=True)
    ap.add_argument("--prefix", required=True)
    ap.add_argument("--ca")
    ap.add_argument("--cert")
    ap.add_argument("--key")
    ap.add_argument("--goal-id", type=int, default=0)
    a = ap.parse_args()
    try:
        out = strict(a) if a.what == "strict" else tls(a)
    except Failed as e:
        print(f"probe {a.what}: {e}", file=sys.stderr)
        return 1
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
