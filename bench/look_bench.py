#!/usr/bin/env python3
"""look_bench: how long a user waits for the first image and for the refined one.

usage: look_bench.py BUILD_DIR [--scene S ...] [--size WxH] [--spp N ...] [--no-window]

For each scene (default: demo), headless: the whole process (load, trace, write a PNG)
at each --spp (default 1, 4, 16), with the cost relative to --spp 1; in the window (under
xvfb-run, where it is installed): the time from the window opening to its first frame and
to --max-spp 16 at rest, and the whole process. Prints one JSON document.
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time


def run(cmd, timeout=600):
    t0 = time.monotonic()
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    wall = time.monotonic() - t0
    if p.returncode != 0:
        sys.exit(f"look_bench: {' '.join(cmd)} failed: {p.stderr.strip()}")
    return wall, p.stdout


def headless(node, scene, size, spp, tmp):
    out = os.path.join(tmp, "still.png")
    wall, text = run([node, "--scene", scene, "--headless", "--size", size, "--spp", str(spp), "--out", out])
    m = re.search(r", ([0-9.]+) s$", text.strip())
    return {"spp": spp, "process_s": round(wall, 3), "render_s": float(m.group(1)) if m else None}


def window(node, scene, size, tmp):
    xvfb = shutil.which("xvfb-run")
    if not xvfb:
        return None
    w, h = (int(v) for v in size.split("x"))
    script = os.path.join(tmp, "wait.json")
    with open(script, "w") as f:
        json.dump({"events": [{"wait": 1}]}, f)
    # Enough frames at rest to reach 16 samples a pixel: one pass a frame.
    wall, text = run([xvfb, "-a", "-s", f"-screen 0 {w + 64}x{h + 64}x24", node, "--scene", scene, "--size", size,
                      "--input-script", script, "--auto-exit-after-frames", "20", "--max-spp", "16", "--no-overlay"])
    m = re.search(r"first frame at ([0-9.e+-]+) s, 16 spp at ([0-9.e+-]+) s", text)
    if not m:
        sys.exit(f"look_bench: the window did not say its times: {text.strip()}")
    return {"process_s": round(wall, 3), "first_frame_s": float(m.group(1)), "spp16_s": float(m.group(2))}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("build")
    ap.add_argument("--scene", action="append", help="scene name or file (repeat); default: demo")
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--spp", type=int, action="append", help="default: 1, 4, 16")
    ap.add_argument("--no-window", action="store_true")
    a = ap.parse_args()
    node = os.path.join(a.build, "interact_node", "interact_node")
    if not os.access(node, os.X_OK):
        sys.exit(f"look_bench: no interact_node in {a.build}/interact_node")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for scene in a.scene or ["demo"]:
            stills = [headless(node, scene, a.size, spp, tmp) for spp in a.spp or [1, 4, 16]]
            base = stills[0]["render_s"]
            for s in stills:
                s["relative_to_first"] = round(s["render_s"] / base, 2) if base else None
            r = {"scene": scene, "size": a.size, "headless": stills}
            if not a.no_window:
                r["window"] = window(node, scene, a.size, tmp)
            results.append(r)
    json.dump({"benchmark": "look_bench", "results": results}, sys.stdout, indent=2)
    print()


if __name__ == "__main__":
    main()
