#!/usr/bin/env python3
"""select_bench: how soon a click on another object shows an exact split frame.

Starts a precompute node and an interact node (each on its own --threads) that drives a
script: the pointer rests over an object for --hover-ms (the hint), the object is clicked
(selected), dragged for a few frames and left; then the next object, --clicks times. Runs
the script with hints (speculative precomputes) and with --no-hints, and prints one JSON
object: for each, the fraction of clicks whose own frame was an exact split frame on a
ready candidate, and the time from the click to the end of the first exact split frame
(median, 95th percentile), next to the median interaction frame (a split frame's render).

usage: select_bench.py BUILD_DIR [--size WxH] [--clicks N] [--hover-ms MS] [--frame-ms MS]
                       [--threads N] [--depth D]
"""
import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile

# What a click on each selects (the object with its smallest group), in turn.
TARGETS = [["glass_ball"], ["door", "door_handle"], ["mirror"], ["body", "door", "door_handle", "window"],
           ["floor"]]
DRAG_FRAMES = 4
SETTLE_MS = 2500  # after the drag: time for a precompute requested at the click to arrive


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def script(clicks, hover_frames, settle_frames):
    f = [{"select": ["door"]}] + [{} for _ in range(settle_frames)]
    for k in range(clicks):
        target = TARGETS[k % len(TARGETS)]
        f.append({"hover": target})
        f += [{} for _ in range(hover_frames - 1)]
        f.append({"select": target, "hover": []})  # the click; the pointer then drags
        for _ in range(DRAG_FRAMES):
            f.append({"translate": {"object": target[0], "by": [0.01, 0.0, 0.0]}})
        f += [{} for _ in range(settle_frames)]
    return {"frames": f}


def percentile(values, p):
    v = sorted(values)
    if not v:
        return None
    k = (len(v) - 1) * p / 100.0
    lo, hi = int(k), min(int(k) + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (k - lo)


def run(a, hints, tmp):
    port = free_port()
    pre = subprocess.Popen([f"{a.build}/precompute_node/precompute_node", "--listen", f"tcp://127.0.0.1:{port}",
                            "--threads", str(a.threads)], stderr=subprocess.DEVNULL)
    hover_frames = max(1, round(a.hover_ms / a.frame_ms))
    settle_frames = max(1, round(SETTLE_MS / a.frame_ms))
    try:
        path = os.path.join(tmp, f"s{int(hints)}.json")
        with open(path, "w") as f:
            json.dump(script(a.clicks, hover_frames, settle_frames), f)
        out = os.path.join(tmp, f"o{int(hints)}")
        cmd = [f"{a.build}/interact_node/interact_node", "--headless", "--size", a.size, "--depth", str(a.depth),
               "--script", path, "--out", out, "--connect", f"tcp://127.0.0.1:{port}", "--min-frame-ms",
               str(a.frame_ms), "--threads", str(a.threads), "--max-spp", "1", "--stats-only"]
        if not hints:
            cmd.append("--no-hints")
        subprocess.run(cmd, check=True, stderr=subprocess.DEVNULL, timeout=1200)
        with open(os.path.join(out, "stats.json")) as f:
            stats = json.load(f)
    finally:
        pre.send_signal(signal.SIGTERM)
        try:
            pre.wait(10)
        except subprocess.TimeoutExpired:
            pre.kill()
    frames = stats["frames"]
    # The clicks' frames, by the script's shape.
    clicks = []
    i = 1 + settle_frames
    for _ in range(a.clicks):
        i += hover_frames
        clicks.append(i)
        i += 1 + DRAG_FRAMES + settle_frames
    served, waits, ages, in_frames = 0, [], [], []
    for c in clicks:
        exact = next((j for j in range(c, len(frames)) if frames[j]["mode"] == "split"), None)
        if frames[c]["mode"] == "split" and frames[c].get("candidate"):
            served += 1
            ages.append(frames[c]["frame_age_ms"])
        if exact is not None:
            waits.append(frames[exact]["start_ms"] + frames[exact]["render_ms"] - frames[c]["start_ms"])
            # Against this object's own interaction frame: its split frames while dragged.
            own = [frames[c + d]["render_ms"] for d in range(1, DRAG_FRAMES + 1) if frames[c + d]["mode"] == "split"]
            if own:
                in_frames.append(waits[-1] / statistics.median(own))
    # An interaction frame: the drag frames' split renders (O traced, R's rays updated).
    drags = [frames[c + d]["render_ms"] for c in clicks for d in range(1, DRAG_FRAMES + 1)
             if frames[c + d]["mode"] == "split"]
    link = stats.get("link", {})
    return {
        "hints": hints,
        "clicks": len(clicks),
        "served_at_once": served,
        "fraction_served_at_once": served / len(clicks) if clicks else None,
        "click_to_exact_ms_median": statistics.median(waits) if waits else None,
        "click_to_exact_ms_p95": percentile(waits, 95),
        "clicks_without_exact_frame": len(clicks) - len(waits),
        # The wait in units of the clicked object's own interaction frame (its drag frames).
        "click_to_exact_in_frames_median": statistics.median(in_frames) if in_frames else None,
        "interaction_frame_ms_median": statistics.median(drags) if drags else None,
        "candidate_age_ms_median": statistics.median(ages) if ages else None,
        "candidates_received": link.get("candidates"),
        "candidates_stale": link.get("candidates_stale"),
        "hints_sent": link.get("hints_sent"),
        "last_compute_ms": link.get("precompute_node", {}).get("last_compute_ms"),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("build")
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--clicks", type=int, default=10)
    ap.add_argument("--hover-ms", type=int, default=600, help="the pointer rests this long before each click")
    ap.add_argument("--frame-ms", type=int, default=40, help="the script's pace (--min-frame-ms)")
    ap.add_argument("--threads", type=int, default=1, help="each node's worker threads")
    ap.add_argument("--depth", type=int, default=1)
    a = ap.parse_args()
    if a.clicks < 1 or a.hover_ms < 0 or a.frame_ms < 1:
        sys.exit("select_bench: --clicks and --frame-ms must be positive, --hover-ms not negative")
    for node in ("precompute_node/precompute_node", "interact_node/interact_node"):
        if not os.access(os.path.join(a.build, node), os.X_OK):
            sys.exit(f"select_bench: no {node} in {a.build}")
    with tempfile.TemporaryDirectory() as tmp:
        results = [run(a, True, tmp), run(a, False, tmp)]
    print(json.dumps({"benchmark": "select_bench", "size": a.size, "depth": a.depth, "hover_ms": a.hover_ms,
                      "frame_ms": a.frame_ms, "threads_each": a.threads, "results": results}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
