#!/usr/bin/env python3
"""wall_bench: precompute nodes serving the views of a projection wall.

Starts precompute nodes, a wall's state owner and one interact node per view (all on this
host), plays a script for a number of seconds and prints one JSON object: for each view,
the precompute rate (G-buffers it received per second), its interaction rate (frames
rendered per second, and the mean time a frame took), and how its frames were made. The
rates count from each view's first frame made of a received G-buffer (after a warm-up in
which views trace fully while the first precomputes of every view are made).
Two motions: "head" (the tracked head sways: every state needs new G-buffers) and "door"
(the head is still, the door turns: only O changes, the split path's case).

Three layouts of nodes: "shared" (one precompute node for every view), "own" (each view
its own node), and "bands": one view served by two row-band nodes (--connect A,B), against
the same view served by one node; band_speedup is the ratio of its precompute rates.
Every node gets --threads threads, as a host of its own would: on a host with fewer cores
than the nodes' threads together they share them, and the figures say what that host does.

usage: wall_bench.py BUILD_DIR [--size WxH] [--views N] [--seconds S] [--warmup S] [--threads T]
                     [--layouts shared,own,bands] [--motions head,door]
"""
import json
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wall(size, views):
    """`views` mono screens side by side, a quarter turn between the first and the last."""
    w, h = size
    screens = []
    for i in range(views):
        a = math.radians(-45 + 90 * i / max(1, views - 1)) if views > 1 else 0.0
        c = [4.0 * math.sin(a), 0.0, 4.5 - 4.0 * math.cos(a)]  # each faces the head at z = 4.5
        right = [math.cos(a), 0.0, math.sin(a)]
        half = 1.6
        ll = [c[0] - half * right[0], -0.2, c[2] - half * right[2]]
        lr = [c[0] + half * right[0], -0.2, c[2] + half * right[2]]
        ul = [ll[0], -0.2 + 2 * half * h / w, ll[2]]
        screens.append({"name": f"s{i}", "lower_left": ll, "lower_right": lr, "upper_left": ul})
    return {"size": [w, h], "head": {"position": [0.3, 1.5, 4.5]}, "screens": screens}


def script(motion, frames):
    f = [{"select": ["door"]}]
    for i in range(frames):
        if motion == "head":
            f.append({"head": {"position": [0.3 + 0.2 * math.sin(i / 15), 1.5, 4.5]}})
        else:
            f.append({"rotate": {"object": "door", "axis": [0, 1, 0], "deg": 0.5 if (i // 20) % 2 == 0 else -0.5,
                                 "pivot": [0.7, 0.4, 0.9]}})
    return {"frames": f}


def run(build, size, views, seconds, warmup, threads, motion, tmp, nodes="shared", bands=1):
    """`nodes`: "shared" (one precompute node), "own" (one a view); each view's link to
    `bands` nodes of its own, one a band of its rows, where bands > 1."""
    node = f"{build}/interact_node/interact_node"
    with open(os.path.join(tmp, "wall.json"), "w") as f:
        json.dump(wall(size, views), f)
    pace_ms = 16  # a 60 Hz tracker
    with open(os.path.join(tmp, f"{motion}.json"), "w") as f:
        json.dump(script(motion, int((seconds + warmup) * 1000 / pace_ms)), f)
    bus = f"tcp://127.0.0.1:{free_port()}"
    count = 1 if nodes == "shared" else views * bands
    pre_eps = [f"tcp://127.0.0.1:{free_port()}" for _ in range(count)]

    def connect(i):
        if nodes == "shared":
            return pre_eps[0]
        return ",".join(pre_eps[i * bands:(i + 1) * bands])

    procs = []
    try:
        for ep in pre_eps:
            procs.append(subprocess.Popen([f"{build}/precompute_node/precompute_node", "--listen", ep,
                                           "--threads", str(threads)], stderr=subprocess.DEVNULL))
        procs.append(subprocess.Popen([node, "--wall", os.path.join(tmp, "wall.json"), "--publish", bus, "--script",
                                       os.path.join(tmp, f"{motion}.json"), "--min-frame-ms", str(pace_ms),
                                       "--wait-subscribers", str(views)], stderr=subprocess.DEVNULL))
        view_procs = []
        for i in range(views):
            out = os.path.join(tmp, f"{motion}-s{i}")
            view_procs.append((out, subprocess.Popen(
                [node, "--headless", "--wall", os.path.join(tmp, "wall.json"), "--subscribe", bus, "--view", f"s{i}",
                 "--connect", connect(i), "--out", out, "--stats-only", "--threads", str(threads)],
                stderr=subprocess.DEVNULL)))
        procs += [p for _, p in view_procs]
        time.sleep(warmup + seconds)
        for _, p in view_procs:
            p.send_signal(signal.SIGTERM)
        for _, p in view_procs:
            p.wait(30)
        result = []
        for out, _ in view_procs:
            with open(os.path.join(out, "stats.json")) as f:
                s = json.load(f)
            link = s.get("link", {})
            served = s.get("served", {"renders": 0, "seconds": 0.0})
            result.append({
                "view": s["view"],
                "measured_s": round(served["seconds"], 2),
                # The view's G-buffers: in row bands, those assembled of its bands' frames.
                "precompute_rate_hz": round(link.get("assembled", link.get("frames", 0)) / s["seconds"], 2),
                # None where the first received G-buffer came too late to time a rate.
                "interaction_rate_hz": (round(served["renders"] / served["seconds"], 2)
                                        if served["seconds"] >= 0.5 else None),
                "render_ms_mean": round(s["render_ms_mean"], 2),
                "renders_by_mode": s["renders_by_mode"],
                # With bands: the top band's node's.
                "precompute_ms_last": round(link.get("precompute_node", {}).get("last_compute_ms", 0.0), 2),
            })
            if bands > 1:
                result[-1]["bands"] = bands
                result[-1]["assembled"] = link.get("assembled", 0)
                result[-1]["assemble_ms_last"] = round(link.get("assemble_ms", 0.0), 3)
        return result
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()


def main():
    args = sys.argv[1:]
    if not args or args[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0 if args else 2
    build = args[0]
    opts = dict(zip(args[1::2], args[2::2]))
    w, h = (int(x) for x in opts.get("--size", "640x360").split("x"))
    views = int(opts.get("--views", "4"))
    seconds = float(opts.get("--seconds", "4"))
    warmup = float(opts.get("--warmup", "4"))
    threads = int(opts.get("--threads", str(os.cpu_count() or 1)))
    layouts = opts.get("--layouts", "own,bands").split(",")
    motions = opts.get("--motions", "head").split(",")
    bad = [x for x in layouts if x not in ("shared", "own", "bands")] + [m for m in motions if m not in ("head", "door")]
    if bad:
        print(f"wall_bench: unknown layout or motion {bad[0]!r}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        report = {"bench": "wall", "size": f"{w}x{h}", "views": views, "seconds": seconds, "warmup_s": warmup,
                  "threads": threads, "cores": os.cpu_count(), "layouts": {}}
        for layout in layouts:
            out = report["layouts"][layout] = {}
            for motion in motions:
                if layout != "bands":
                    out[motion] = run(build, (w, h), views, seconds, warmup, threads, motion, tmp, layout)
                    continue
                # One view, one node against the same view, two nodes a band each.
                one = run(build, (w, h), 1, seconds, warmup, threads, motion, tmp, "own")[0]
                two = run(build, (w, h), 1, seconds, warmup, threads, motion, tmp, "own", bands=2)[0]
                rate = one["precompute_rate_hz"]
                out[motion] = {"one_node": one, "two_band_nodes": two,
                               "band_speedup": round(two["precompute_rate_hz"] / rate, 2) if rate else None}
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
