#!/usr/bin/env python3
"""link_bench: the interaction rate of a scripted session over a link with latency.

Starts a precompute node, a delay proxy (one-way delay D each way) and an interact node
that drives a script (select the door, then move it every frame); reads the interact
node's stats.json and prints one JSON object: for each delay, the median update time of
the frames that used the precompute node's G-buffers, the resulting rate, its ratio to
the rate at no delay, how many frames used the link, and the frame ages.

usage: link_bench.py BUILD_DIR [--size WxH] [--frames N] [--delays 0,50,150]
"""
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def script(frames):
    f = [{"select": ["door"]}] + [{} for _ in range(30)]
    for i in range(frames):
        f.append({"rotate": {"object": "door", "axis": [0, 1, 0], "deg": 0.5 if (i // 20) % 2 == 0 else -0.5,
                             "pivot": [0.7, 0.4, 0.9]}})
    return {"frames": f}


def run(build, size, frames, delay, tmp):
    pre_port = free_port()
    pre = subprocess.Popen([f"{build}/precompute_node/precompute_node", "--listen", f"tcp://127.0.0.1:{pre_port}"],
                           stderr=subprocess.DEVNULL)
    proxy = None
    port = pre_port
    if delay > 0:
        port = free_port()
        proxy = subprocess.Popen([f"{build}/tests/delay_proxy", "--listen", str(port), "--to", str(pre_port),
                                  "--delay-ms", str(delay), "--max-seconds", "300"])
    try:
        path = os.path.join(tmp, f"s{delay}.json")
        with open(path, "w") as f:
            json.dump(script(frames), f)
        out = os.path.join(tmp, f"o{delay}")
        subprocess.run([f"{build}/interact_node/interact_node", "--headless", "--size", size, "--script", path,
                        "--out", out, "--connect", f"tcp://127.0.0.1:{port}", "--min-frame-ms", "10",
                        "--stats-only"],
                       check=True, stderr=subprocess.DEVNULL, timeout=600)
        with open(os.path.join(out, "stats.json")) as f:
            stats = json.load(f)["frames"]
    finally:
        for p in (pre, proxy):
            if p:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
    moving = stats[31:]
    linked = [f for f in moving if f["source"] == "tcp" and f["mode"] == "split"]
    updates = [f["update_ms"] for f in linked]
    first = next((i for i, f in enumerate(stats) if f["source"] == "tcp"), None)
    return {
        "delay_ms": delay,
        "frames": len(moving),
        "frames_over_link": len(linked),
        "median_update_ms": statistics.median(updates) if updates else None,
        "rate_hz": 1000.0 / statistics.median(updates) if updates else None,
        "first_linked_frame": first,
        # The age of the G-buffer when it was first used: request, precompute, transfer.
        "first_frame_age_ms": stats[first]["frame_age_ms"] if first is not None else None,
    }


def main():
    args = sys.argv[1:]
    if not args or args[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0
    build = args[0]
    size, frames, delays = "1280x720", 80, [0, 50, 150]
    i = 1
    while i < len(args):
        if args[i] == "--size":
            size = args[i + 1]
        elif args[i] == "--frames":
            frames = int(args[i + 1])
        elif args[i] == "--delays":
            delays = [int(d) for d in args[i + 1].split(",")]
        else:
            print(f"link_bench: unknown option '{args[i]}'", file=sys.stderr)
            return 1
        i += 2
    with tempfile.TemporaryDirectory() as tmp:
        results = [run(build, size, frames, d, tmp) for d in delays]
    base = results[0]["rate_hz"]
    for r in results:
        r["rate_over_no_delay"] = r["rate_hz"] / base if base and r["rate_hz"] else None
    print(json.dumps({"benchmark": "link_bench", "size": size, "results": results}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
