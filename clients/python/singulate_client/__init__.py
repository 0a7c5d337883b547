"""Python client of the singulate daemon (`singulate run`).

    from singulate_client import Client
    with Client("tcp/127.0.0.1:7447") as c:
        c.wait_alive()
        print(c.status())
        gid = c.goal(0.0705, 0.16, 0.90)
        st = c.wait_applied(gid)          # the first state that echoes the goal
        for plan in c.plans(timeout=2):   # decoded dicts, protobuf or JSON daemon alike
            print(plan["seq"], plan["best_cost"])
            break

Messages are decoded from the daemon's default protobuf, or from JSON when it runs with
`zenoh.encoding = "json"` (by the sample's encoding), into the same dicts: the fields of
proto/singulate.proto under their names. `wire.pb` is the generated protobuf module.
"""
from . import wire
from .client import DEFAULT_CONNECT, DEFAULT_PREFIX, STREAMS, Client, DaemonError, Keys, Stream
from .wire import decode, decode_message, decode_sample, encode, from_dict, pb, to_dict

__version__ = "0.1.0"

__all__ = ["Client", "DaemonError", "Keys", "Stream", "STREAMS", "DEFAULT_CONNECT", "DEFAULT_PREFIX",
           "wire", "pb", "decode", "decode_message", "decode_sample", "encode", "from_dict", "to_dict"]
