#!/usr/bin/env python3
"""depth_sweep: what a ray depth costs the split path, depth by depth.

Runs frame_bench (for each object: the door, the glass ball) and handoff_bench at each
depth and prints one JSON object: per depth and object, the G-buffer's bytes per pixel,
the precompute and a full trace (ms, and their ratio), the interaction frame (ms, and its
ratio to the same object's frame at the first depth); per depth, the door's frame on the
wire per compression, its decode and the shared-memory hand-off. Timings on a shared
machine are noisy: compare ratios within one run, or rerun.

usage: depth_sweep.py BUILD_DIR [--size WxH] [--frames N] [--depths 1,2,3,5,8]
                      [--objects door,glass_ball]
"""
import json
import subprocess
import sys


def run(cmd):
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        print(f"depth_sweep: {' '.join(cmd)} failed: {out.stderr.strip()}", file=sys.stderr)
        sys.exit(1)
    return json.loads(out.stdout)


def main():
    args = sys.argv[1:]
    if not args or args[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if args else 1
    build, opts = args[0], dict(zip(args[1::2], args[2::2]))
    size = opts.get("--size", "1280x720")
    frames = opts.get("--frames", "5")
    depths = [int(d) for d in opts.get("--depths", "1,2,3,5,8").split(",")]
    objects = opts.get("--objects", "door,glass_ball").split(",")
    rows, first = [], {}
    for depth in depths:
        row = {"depth": depth, "objects": {}}
        for obj in objects:
            f = run([f"{build}/bench/frame_bench", "--object", obj, "--size", size, "--depth", str(depth),
                     "--frames", frames])
            first.setdefault(obj, f["interact_ms"])
            row["objects"][obj] = {
                "bytes_per_pixel": f["bytes_per_pixel"], "full_ms": f["full_ms"],
                "precompute_ms": f["precompute_ms"], "precompute_over_full": f["precompute_over_full"],
                "interact_ms": f["interact_ms"],
                "interact_over_first_depth": round(f["interact_ms"] / first[obj], 3),
                "max_abs_diff": f["max_abs_diff"],
            }
        # handoff_bench's frame is the door's.
        h = run([f"{build}/bench/handoff_bench", "--size", size, "--depth", str(depth), "--frames", frames])
        row["wire_bytes_per_pixel"] = {c: v["bytes_per_pixel"] for c, v in h["frame"].items()}
        row["decode_ms"] = {c: v["decode_ms"] for c, v in h["frame"].items()}
        row["shm_handoff_ms"] = h["shm"]["no_checksum"]["handoff_ms"]
        rows.append(row)
    print(json.dumps({"benchmark": "depth_sweep", "size": size, "frames": int(frames), "depths": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
