#!/usr/bin/env python3
"""Replays the planning work that `singulate perf --export DIR` wrote with MuJoCo's own
multithreaded `mujoco.rollout` (PyPI `mujoco`, what Judo uses), on 1 and 2 threads, and
prints one JSON line: ours_replans_per_s, peer_replans_per_s_1t, peer_replans_per_s_2t and
ratio (ours over the better peer).

The peer replays open-loop the per-step controls our impedance controller computed, so it
does less work per step than our rollouts (no controller, no cost terms): the ratio is a
conservative figure for us. Both should run on the same quiet machine, one after the other.

Usage: singulate perf --export /tmp/peer && python3 scripts/peer_rollout.py /tmp/peer
"""
import argparse
import importlib.metadata
import json
import pathlib
import sys
import time

try:
    import mujoco
    import numpy as np
    from mujoco import rollout
except ImportError as e:  # pragma: no cover - a setup problem, said plainly
    sys.exit(f"peer_rollout.py needs the PyPI package mujoco (pip install mujoco): {e}")


def load(directory):
    d = pathlib.Path(directory)
    try:
        ex = json.loads((d / "rollouts.json").read_text())
        model = mujoco.MjModel.from_xml_path(str(d / "scene.xml"))
    except (OSError, ValueError) as e:
        sys.exit(f"{d}: not a `singulate perf --export` directory: {e}")
    data = mujoco.MjData(model)
    data.time = ex["time"]
    data.qpos[:] = ex["qpos"]
    data.qvel[:] = ex["qvel"]
    if model.na:
        data.act[:] = ex["act"]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    n, steps, nu = ex["rollouts"], ex["steps"], ex["nu"]
    if nu != model.nu:
        sys.exit(f"{d}: {nu} controls per step in rollouts.json, the model has {model.nu}")
    ctrl = np.asarray(ex["ctrl"], dtype=np.float64).reshape(n, steps, nu)
    return model, np.tile(state, (n, 1)), ctrl, ex


def rate(model, init, ctrl, nthread, seconds):
    """Replans per second: one replan = every rollout of the exported iteration."""
    datas = [mujoco.MjData(model) for _ in range(nthread)]
    pool = nthread > 1
    rollout.rollout(model, datas, init, ctrl, persistent_pool=pool)  # warm-up
    count, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds or count < 3:
        rollout.rollout(model, datas, init, ctrl, persistent_pool=pool)
        count += 1
    return count / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dir", help="directory written by `singulate perf --export DIR`")
    ap.add_argument("--seconds", type=float, default=3.0, help="seconds per measurement")
    a = ap.parse_args()
    model, init, ctrl, ex = load(a.dir)
    one = rate(model, init, ctrl, 1, a.seconds)
    two = rate(model, init, ctrl, 2, a.seconds)
    if pool_shutdown := getattr(rollout, "shutdown_persistent_pool", None):
        pool_shutdown()
    ours = ex["ours_replans_per_s"]
    print(json.dumps({
        "ours_replans_per_s": ours,
        "peer_replans_per_s_1t": one,
        "peer_replans_per_s_2t": two,
        "ratio": ours / max(one, two),
        "rollouts": ex["rollouts"],
        "steps": ex["steps"],
        "ours_workers": ex["workers"],
        "peer": f"mujoco {importlib.metadata.version('mujoco')} rollout",
    }))


if __name__ == "__main__":
    main()
