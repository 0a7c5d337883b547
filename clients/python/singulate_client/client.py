"""A Zenoh peer that talks to the singulate daemon, as `singulate client` does: commands
(goal, perturb, reset) as protobuf, params and status queries, the published streams
decoded whatever the daemon's `zenoh.encoding`, and the command-latency measurement.

Keys, under the prefix (default `singulate/sim0`; the daemon's `zenoh.prefix`):
`state`, `plan`, `metrics`, `episode`, `errors` (published), `cmd/goal`, `cmd/perturb`,
`cmd/reset` (commands), `params`, `status` (queryables), `alive` (liveliness token).
"""
import collections
import json
import math
import random
import sys
import threading
import time

import zenoh

from . import wire

DEFAULT_CONNECT = "tcp/127.0.0.1:7447"
DEFAULT_PREFIX = "singulate/sim0"
STREAMS = ("state", "plan", "metrics", "episode", "errors")


class DaemonError(RuntimeError):
    """The daemon is not there, did not answer, or refused (the message says which)."""


class Keys:
    """Every key expression of the daemon under one prefix (as src/service/mod.rs `Keys`)."""

    def __init__(self, prefix=DEFAULT_PREFIX):
        k = lambda s: f"{prefix}/{s}"  # noqa: E731
        self.prefix = prefix
        self.state, self.plan, self.metrics = k("state"), k("plan"), k("metrics")
        self.episode, self.errors = k("episode"), k("errors")
        self.goal, self.perturb, self.reset = k("cmd/goal"), k("cmd/perturb"), k("cmd/reset")
        self.commands = k("cmd/**")
        self.params, self.status, self.alive = k("params"), k("status"), k("alive")


def _enc(s):
    return zenoh.Encoding(s)


def _header():
    return {"schema_version": wire.SCHEMA_VERSION, "seq": 0, "stamp_unix_ns": time.time_ns(), "sim_time_s": 0.0}


class Stream:
    """An iterator over one topic's decoded messages (dicts, or protobuf messages with
    `message=True`), in arrival order. It keeps the newest `maxlen` unread messages (the
    oldest are dropped, and counted in `dropped`), so a slow reader never holds up Zenoh.
    `next(timeout)` returns None when none comes in time; iteration stops at `timeout` (of
    silence) if one was given. `close()` (or leaving a `with` block) ends the subscription."""

    def __init__(self, client, topic, maxlen=10000, timeout=None, message=False):
        self.topic, self.timeout, self.dropped = topic, timeout, 0
        self._q = collections.deque()
        self._maxlen = maxlen
        self._cv = threading.Condition()
        self._sub = client.subscribe(topic, self._push, message=message)

    def _push(self, m):
        with self._cv:
            if len(self._q) >= self._maxlen:
                self._q.popleft()
                self.dropped += 1
            self._q.append(m)
            self._cv.notify()

    def next(self, timeout=None):
        """The next message, or None after `timeout` seconds (None: wait for ever)."""
        with self._cv:
            if not self._cv.wait_for(lambda: self._q, timeout):
                return None
            return self._q.popleft()

    def pending(self):
        """Messages received and not read yet."""
        with self._cv:
            return len(self._q)

    def __iter__(self):
        return self

    def __next__(self):
        m = self.next(self.timeout)
        if m is None:
            raise StopIteration
        return m

    def close(self):
        try:
            self._sub.undeclare()
        except Exception:  # noqa: BLE001 (the session may be closed already)
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class Client:
    """A session with the daemon.

        with Client("tcp/127.0.0.1:7447") as c:
            c.wait_alive()
            for st in c.stream("state", timeout=5):
                print(st["tick"], st["boxes"][st["scenario"]]["pos"])

    `connect`: the daemon's endpoint (or a list of them); `prefix`: its `zenoh.prefix`;
    `config`: a ready `zenoh.Config` instead (e.g. with TLS); `session`: an open Zenoh
    session to use (not closed by `close`); `json_commands`: send commands and queries as
    JSON instead of protobuf (the daemon reads both).
    """

    def __init__(self, connect=DEFAULT_CONNECT, prefix=DEFAULT_PREFIX, *, config=None, session=None,
                 mode="peer", json_commands=False, timeout=5.0):
        self.keys = Keys(prefix)
        self.timeout = timeout
        self.json_commands = json_commands
        self._own = session is None
        if session is None:
            if config is None:
                config = zenoh.Config()
                config.insert_json5("mode", json.dumps(mode))
                eps = [connect] if isinstance(connect, str) else list(connect)
                config.insert_json5("connect/endpoints", json.dumps(eps))
                config.insert_json5("scouting/multicast/enabled", "false")
            session = zenoh.open(config)
        self.session = session
        # Ids from the wall clock (ns), as `singulate client` gives them: a later client's ids are
        # above an earlier one's, so an echo (`last_cmd_id >= id`) is never an older command's.
        self._ids = time.time_ns()
        self._lock = threading.Lock()

    # -- session --------------------------------------------------------------------------
    def close(self):
        if self._own:
            self.session.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def alive(self, timeout=0.5):
        """Whether the daemon's liveliness token (`<prefix>/alive`) is visible."""
        for r in self.session.liveliness().get(self.keys.alive, timeout=timeout):
            if r.ok is not None:
                return True
        return False

    def wait_alive(self, timeout=None):
        """Waits until the daemon is alive; DaemonError after `timeout` s (default: the
        client's)."""
        deadline = time.time() + (self.timeout if timeout is None else timeout)
        while True:
            if self.alive():
                return
            if time.time() >= deadline:
                raise DaemonError(f"no singulate daemon is alive on {self.keys.alive} (is `singulate run` up?)")
            time.sleep(0.05)

    def next_id(self):
        """A fresh command id (echoed in `state.last_cmd_id` once the plant applied it)."""
        with self._lock:
            self._ids += 1
            return self._ids

    # -- streams --------------------------------------------------------------------------
    def subscribe(self, topic, callback, message=False):
        """Calls `callback(msg)` with every message on `topic` (`state`, `plan`, `metrics`,
        `episode`, `errors`), decoded to a dict (`message=True`: the protobuf message). The
        callback runs on a Zenoh thread. Returns the Zenoh subscriber (`.undeclare()`)."""
        if topic not in STREAMS:
            raise ValueError(f"unknown stream `{topic}` (streams: {', '.join(STREAMS)})")
        key = getattr(self.keys, topic)

        def on_sample(sample):
            try:
                b = sample.payload.to_bytes()
                enc = wire.encoding_of(sample)
                m = wire.decode_message(topic, b, enc) if message else wire.decode(topic, b, enc)
            except Exception as e:  # noqa: BLE001 (one bad sample must not end the stream)
                print(f"singulate_client: undecodable {topic} sample: {e}", file=sys.stderr)
                return
            callback(m)

        return self.session.declare_subscriber(key, on_sample)

    def stream(self, topic, timeout=None, maxlen=10000, message=False):
        """A `Stream` (an iterator) over `topic`'s decoded messages."""
        return Stream(self, topic, maxlen=maxlen, timeout=timeout, message=message)

    def states(self, timeout=None, **kw):
        """A `Stream` of `state` (sim time, joints, pads, boxes, goal, last_cmd_id, ...)."""
        return self.stream("state", timeout=timeout, **kw)

    def plans(self, timeout=None, **kw):
        """A `Stream` of `plan` (seq, knots, best cost, compute time, rollouts)."""
        return self.stream("plan", timeout=timeout, **kw)

    def next_state(self, timeout=None):
        """The next state published (dict), or DaemonError."""
        with self.states() as s:
            st = s.next(self.timeout if timeout is None else timeout)
        if st is None:
            raise DaemonError(f"no state on {self.keys.state} (is `singulate run` up?)")
        return st

    # -- commands -------------------------------------------------------------------------
    def _put(self, topic, key, fields):
        payload, enc = wire.encode(topic, fields, self.json_commands)
        self.session.put(key, payload, encoding=_enc(enc))

    def goal(self, x, y, z, id=None):
        """Sends a new goal for the focus box; returns the command id."""
        id = self.next_id() if id is None else id
        self._put("cmd/goal", self.keys.goal, {"header": _header(), "id": id, "pos": [x, y, z]})
        return id

    def perturb(self, body, force=None, torque=None, duration_s=0.0, pos=None, quat=None, linvel=None,
                angvel=None, id=None):
        """A wrench (`force`/`torque` [3] for `duration_s`) on a named body (`box0`, `pallet`,
        ...), or a pose/velocity reset of a free body (`pos` [3], `quat` [w,x,y,z], `linvel`,
        `angvel`); returns the command id."""
        if force is None and torque is None and pos is None:
            raise ValueError("perturb: give force/torque (a wrench) or pos (a pose reset)")
        id = self.next_id() if id is None else id
        m = {"header": _header(), "id": id, "body": body, "duration_s": duration_s}
        for k, v in (("force", force), ("torque", torque), ("pos", pos), ("quat", quat),
                     ("linvel", linvel), ("angvel", angvel)):
            if v is not None:
                m[k] = list(v)
        self._put("cmd/perturb", self.keys.perturb, m)
        return id

    def reset(self, scenario=None, seed=None, id=None):
        """Resets to scenario K (default: the current one), optionally with a new planner
        seed; returns the command id."""
        id = self.next_id() if id is None else id
        m = {"header": _header(), "id": id}
        if scenario is not None:
            m["scenario"] = scenario
        if seed is not None:
            m["seed"] = seed
        self._put("cmd/reset", self.keys.reset, m)
        return id

    def wait_applied(self, id, timeout=None):
        """Waits for the first state that echoes command `id` (or a later one); that state."""
        deadline = time.time() + (self.timeout if timeout is None else timeout)
        with self.states() as s:
            while True:
                st = s.next(max(0.0, deadline - time.time()))
                if st is None:
                    raise DaemonError(f"command {id} not applied in time")
                if st["last_cmd_id"] >= id:
                    return st

    # -- queries --------------------------------------------------------------------------
    def query(self, key, reply_type, request=None, request_type=None, timeout=None):
        """One query on `key` (a request dict sent as protobuf, or JSON with json_commands);
        the first reply decoded as `reply_type` (dict). DaemonError when none comes."""
        kw = {"timeout": self.timeout if timeout is None else timeout}
        if request is not None:
            payload, enc = wire.encode(request_type, request, self.json_commands)
            kw.update(payload=payload, encoding=_enc(enc))
        for r in self.session.get(key, **kw):
            if r.ok is None:
                raise DaemonError(f"error reply on {key}: {r.err.payload.to_bytes().decode(errors='replace')}")
            return wire.decode_sample(reply_type, r.ok)
        raise DaemonError(f"no reply on {key} (is `singulate run` up?)")

    def status(self):
        """The daemon's status: version, uptime_s, timing, planner, scenario, episodes,
        replans, commands, errors, rollouts."""
        return self.query(self.keys.status, "Status")

    def params_get(self, key=""):
        """The reply to a get: {ok, reason, values_toml} (all values when `key` is '')."""
        return self.query(self.keys.params, "ParamsReply", {"key": key}, "ParamsRequest")

    def params_set(self, *assignments, check=False, **values):
        """Sets keys live, all or nothing: `params_set("planner.rollouts=26")` or
        `params_set(**{"cost.weights.bring": 2.0})` (values as TOML: strings are quoted).
        The reply {ok, reason, values_toml}; `check=True` raises DaemonError on a refusal."""
        sets = list(assignments) + [f"{k}={_toml(v)}" for k, v in values.items()]
        r = self.query(self.keys.params, "ParamsReply", {"set": sets}, "ParamsRequest")
        if check and not r["ok"]:
            raise DaemonError(f"refused: {r['reason']}")
        return r

    def param(self, key):
        """One configuration value, parsed from the TOML reply (str, number, bool, list)."""
        r = self.params_get(key)
        if not r["ok"]:
            raise DaemonError(r["reason"])
        _, _, v = r["values_toml"].partition("=")
        return _parse_toml_value(v.strip())

    # -- latency --------------------------------------------------------------------------
    def latency(self, count=20, tick_s=None):
        """Command → applied latency, as `singulate client latency`: `count` goals (the
        current goal again, so nothing moves), each waiting a random part of a plant tick
        before it leaves; per goal the daemon's own stamps split it into to-the-daemon and
        to-the-plant. Returns the report (dict; percentiles p50/p99/max/n in seconds)."""
        if tick_s is None:
            try:
                tick_s = 1.0 / float(self.param("plant.rate_hz"))
            except (DaemonError, TypeError, ValueError):
                tick_s = 0.002
        metrics = []
        msub = self.subscribe("metrics", metrics.append)
        applied, to_daemon, to_plant, echo, ages, lost = [], [], [], [], [], 0
        rng = random.Random(0x1A7E)
        with self.states() as states:
            first = states.next(self.timeout)
            if first is None:
                msub.undeclare()
                raise DaemonError(f"no state on {self.keys.state} in {self.timeout} s")
            goal = first["goal"]
            for _ in range(count):
                time.sleep(tick_s * rng.random())
                while states.next(0) is not None:  # only states after the send count
                    pass
                sent, t0 = time.time_ns(), time.perf_counter()
                id = self.goal(*goal)
                deadline = t0 + 2.0
                while True:
                    st = states.next(max(0.0, deadline - time.perf_counter()))
                    if st is None:
                        lost += 1
                        break
                    ages.append(st["plan_age_s"])
                    if st["last_cmd_id"] >= id:
                        rx, done = st["last_cmd_received_unix_ns"], st["last_cmd_applied_unix_ns"]
                        applied.append(max(0, done - sent) * 1e-9)
                        to_daemon.append(max(0, rx - sent) * 1e-9)
                        to_plant.append(max(0, done - rx) * 1e-9)
                        echo.append(time.perf_counter() - t0)
                        break
        t_end = time.time() + 1.5
        while not metrics and time.time() < t_end:
            time.sleep(0.02)
        msub.undeclare()
        return {"count": count, "lost": lost, "command_to_applied_s": _pct(applied),
                "command_to_daemon_s": _pct(to_daemon), "daemon_to_applied_s": _pct(to_plant),
                "command_to_state_echo_s": _pct(echo), "plan_age_at_use_s": _pct(ages),
                "metrics": metrics[-1] if metrics else None}


def _pct(v):
    if not v:
        return None
    v = sorted(v)
    q = lambda p: v[min(max(math.ceil(len(v) * p), 1), len(v)) - 1]  # noqa: E731
    return {"p50": q(0.5), "p99": q(0.99), "max": v[-1], "n": len(v)}


def _toml(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return repr(v)


def _parse_toml_value(s):
    try:
        import tomllib  # Python >= 3.11
        return tomllib.loads(f"v = {s}")["v"]
    except ImportError:
        pass
    low = s.lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        return json.loads(s)
    except ValueError:
        return s
