"""What the client scripts beside this file share: the daemon's address arguments and a Zenoh
peer session connected to it (no multicast scouting). Not a user example: see
examples/python/client.py for a self-contained one."""
import json

import zenoh


def add_daemon_args(ap):
    """--connect and --prefix, with the daemon's defaults."""
    ap.add_argument("--connect", default="tcp/127.0.0.1:7447", help="the daemon's Zenoh endpoint")
    ap.add_argument("--prefix", default="singulate/sim0", help="the daemon's key prefix")


def open_session(connect):
    """A Zenoh peer session connected to `connect`."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)
