#!/usr/bin/env python3
"""Bounded soak of a running daemon on loopback: several clients publish goals,
perturbations and param changes at a high rate while others subscribe; prints one JSON
report (state rate held, tick lateness p99, missed ticks, RSS start/end, errors answered).

    singulate run --set zenoh.encoding=json & python3 scripts/soak.py --pid $! --seconds 600
"""
import argparse, json, random, threading, time
import zenoh
from daemon_link import add_daemon_args, open_session


def rss_kb(pid):
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def main():
    ap = argparse.ArgumentParser()
    add_daemon_args(ap)
    ap.add_argument("--pid", type=int, required=True, help="daemon pid (for RSS)")
    ap.add_argument("--seconds", type=float, default=600)
    ap.add_argument("--rate-hz", type=float, default=200, help="per publishing client")
    a = ap.parse_args()
    s = open_session(a.connect)
    p = a.prefix
    stats = {"states": 0, "errors": 0, "metrics": [], "sent": 0, "params_ok": 0, "params_rejected": 0}
    lock = threading.Lock()

    def on_state(_):
        with lock:
            stats["states"] += 1

    def on_err(_):
        with lock:
            stats["errors"] += 1

    def on_metrics(smp):
        try:
            m = json.loads(smp.payload.to_bytes())
        except ValueError:
            return
        with lock:
            stats["metrics"].append(m)

    subs = [s.declare_subscriber(f"{p}/state", on_state), s.declare_subscriber(f"{p}/state", lambda _: None),
            s.declare_subscriber(f"{p}/errors", on_err), s.declare_subscriber(f"{p}/metrics", on_metrics),
            s.declare_subscriber(f"{p}/plan", lambda _: None)]
    stop = time.time() + a.seconds
    rss0 = rss_kb(a.pid)

    def goals():
        i = 0
        while time.time() < stop:
            i += 1
            pos = [random.uniform(-0.1, 0.1), random.uniform(0.15, 0.3), random.uniform(0.85, 1.0)]
            bad = i % 10 == 0
            body = {"id": 10_000_000 + i, "pos": pos if not bad else [float("nan"), 0, 1]}
            s.put(f"{p}/cmd/goal", json.dumps(body).replace("NaN", "\"NaN\""), encoding=zenoh.Encoding.APPLICATION_JSON)
            with lock:
                stats["sent"] += 1
            time.sleep(1.0 / a.rate_hz)

    def perturbs():
        i = 0
        while time.time() < stop:
            i += 1
            body = {"id": 20_000_000 + i, "body": "box%d" % (i % 4), "force": [0, 0, random.uniform(0, 2)], "duration_s": 0.01}
            if i % 10 == 0:
                body["body"] = "no_such_body"
            s.put(f"{p}/cmd/perturb", json.dumps(body), encoding=zenoh.Encoding.APPLICATION_JSON)
            with lock:
                stats["sent"] += 1
            time.sleep(1.0 / a.rate_hz)

    def params():
        i = 0
        while time.time() < stop:
            i += 1
            kv = "cost.weights.bring=%.2f" % random.uniform(4, 6) if i % 5 else "planner.rollouts=1"
            for r in s.get(f"{p}/params", payload=json.dumps({"set": [kv]}), encoding=zenoh.Encoding.APPLICATION_JSON, timeout=5.0):
                try:
                    ok = json.loads(r.ok.payload.to_bytes()).get("ok", False)
                except Exception:
                    ok = False
                with lock:
                    stats["params_ok" if ok else "params_rejected"] += 1
            time.sleep(0.05)

    ts = [threading.Thread(target=f) for f in (goals, goals, perturbs, params)]
    t0 = time.time()
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    dt = time.time() - t0
    rss1 = rss_kb(a.pid)
    ms = stats["metrics"]
    rep = {
        "seconds": round(dt, 1),
        "commands_sent": stats["sent"],
        "params_ok": stats["params_ok"], "params_rejected": stats["params_rejected"],
        "errors_answered": stats["errors"],
        "state_rate_hz": round(stats["states"] / dt, 1),
        "tick_lateness_p99_s_worst": max((m.get("tick_lateness_p99_s", 0) for m in ms), default=None),
        "tick_lateness_max_s_worst": max((m.get("tick_lateness_max_s", 0) for m in ms), default=None),
        "missed_ticks": ms[-1].get("missed_ticks") if ms else None,
        "rss_kb_start": rss0, "rss_kb_end": rss1,
        "daemon_alive": rss1 > 0,
    }
    for x in subs:
        x.undeclare()
    s.close()
    print(json.dumps(rep, indent=1))


if __name__ == "__main__":
    main()
