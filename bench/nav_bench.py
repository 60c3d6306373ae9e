#!/usr/bin/env python3
"""nav_bench: what a user sees while the camera moves, in real time.

Each case plays a timed script with interact_node --realtime --measure-error: the camera
rests two seconds (its exact frame arrives: what a user looks at before moving), then moves
for --seconds (an orbit about the target at 30 or 90 degrees a second, a pan (the
camera turning in place), a dolly towards the target, a fly-through (forward and turning
at once)), then stops and holds for --hold seconds. With a precompute node (tcp or shm),
each node is pinned to a core of its own (taskset -c 0 and 1, one thread each), as on a
device of its own; embedded, the interact node has both cores.

Prints one JSON object. For each case, while the camera moves: the presented rate
(frames shown over the motion's time), frame time p50/p95/max and the frames over twice
the budget, PSNR min/p5/median of every frame shown against the full trace of its camera
(exact frames count as exact; the --measure-error figures), the warp's distance from its
source (turn, move: median and max); after the stop: the time to the first exact frame, and
of it the wait before that frame's precompute began (its age subtracted: a link's cases only).
Each case runs "now" (the frame budget at --target-hz, prediction, the navigation scale)
and, unless --no-before, "before" in the same run: no budget and no prediction (the policy of
the build before them: every frame exact, warped with every ray it wants, or traced).

usage: nav_bench.py BUILD_DIR [--scenes demo,mirrors] [--sizes 640x360,1280x720]
                    [--motions orbit30,orbit90,pan,dolly,fly] [--links tcp,shm,embedded]
                    [--seconds 2] [--hold 1.5] [--target-hz 30 (60 at 640x360)] [--no-before]
                    [--no-predict-too] [--window] [--all] [--keep DIR]
Default: the demo at 640x360, an orbit at 30 degrees a second over tcp, now and before.
--all: both scenes, both sizes, every motion, tcp and embedded (and shm), now and before,
       with and without prediction (several minutes: each frame shown is traced again to
       measure it).
--window: also the window's rate under Xvfb (embedded, both cores) while an input script
          orbits (middle drags), now and with no budget.
--keep DIR: each case's stats.json kept in DIR/CASE/ (else in a temporary folder).
"""
import json
import math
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


def sub(a, b):
    return [x - y for x, y in zip(a, b)]


def add(a, b):
    return [x + y for x, y in zip(a, b)]


def scale(a, k):
    return [x * k for x in a]


def norm(a):
    n = math.sqrt(sum(x * x for x in a))
    return [x / n for x in a]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def rotate(v, axis, deg):
    """v rotated about the unit axis by deg (Rodrigues)."""
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    d = sum(x * y for x, y in zip(axis, v))
    k = cross(axis, v)
    return [v[i] * c + k[i] * s + axis[i] * d * (1 - c) for i in range(3)]


def camera_at(start, motion, t, size):
    """The camera of `motion` t seconds in, from the start camera."""
    eye, target, up = start["eye"], start["target"], start["up"]
    forward = norm(sub(target, eye))
    if motion.startswith("orbit"):
        deg = float(motion[len("orbit"):]) * t
        return {"eye": add(target, rotate(sub(eye, target), norm(up), deg)), "target": target}
    if motion == "pan":  # turning in place, 30 degrees a second
        return {"eye": eye, "target": add(eye, rotate(sub(target, eye), norm(up), 30.0 * t))}
    if motion == "dolly":  # towards the target, 10% of the scene's size a second
        step = scale(forward, 0.1 * size * t)
        return {"eye": add(eye, step), "target": add(target, step)}
    if motion == "fly":  # forward 5% a second while turning 15 degrees a second
        step = scale(forward, 0.05 * size * t)
        e = add(eye, step)
        return {"eye": e, "target": add(e, rotate(sub(target, eye), norm(up), 15.0 * t))}
    raise SystemExit(f"nav_bench: unknown motion '{motion}'")


# The camera rests this long first, as a user looks before moving: the exact frame there
# (a 1280x720 precompute on one core here takes up to a second) is what the motion starts
# from. Not measured.
LEAD_IN_S = 2.0


def script(start, motion, seconds, hold, size):
    frames = [{"t_ms": 0.0, "camera": camera_at(start, motion, 0.0, size)}]
    steps = max(1, int(seconds * 20))  # a key a 50 ms; the timeline goes along the screw between
    for i in range(steps + 1):
        t = seconds * i / steps
        frames.append({"t_ms": 1000.0 * (LEAD_IN_S + t), "camera": camera_at(start, motion, t, size)})
    frames.append({"t_ms": 1000.0 * (LEAD_IN_S + seconds + hold)})
    return {"frames": frames}


def interact(build):
    return f"{build}/interact_node/interact_node"


def start_camera(build, scene, size, tmp):
    """The scene's start camera at the size, and its size (the bounds' diagonal)."""
    path = os.path.join(tmp, "probe.json")
    with open(path, "w") as f:
        json.dump({"frames": [{}]}, f)
    out = os.path.join(tmp, "probe")
    subprocess.run([interact(build), "--scene", scene, "--headless", "--size", size, "--script", path, "--out", out,
                    "--realtime", "--stats-only", "--max-spp", "1"], check=True, stderr=subprocess.DEVNULL, timeout=300)
    with open(os.path.join(out, "stats.json")) as f:
        cam = json.load(f)["frames"][0]["camera"]
    listing = subprocess.run([interact(build), "--scene", scene, "--list-objects"], check=True, capture_output=True,
                             text=True, timeout=300).stdout
    lo, hi = [math.inf] * 3, [-math.inf] * 3
    for line in listing.splitlines():
        if " bounds=[" not in line:
            continue
        a, b = line.split(" bounds=")[1].split("..")
        a = [float(x) for x in a.strip("[]").split()]
        b = [float(x) for x in b.strip("[]").split()]
        lo = [min(x, y) for x, y in zip(lo, a)]
        hi = [max(x, y) for x, y in zip(hi, b)]
    return cam, math.sqrt(sum((y - x) ** 2 for x, y in zip(lo, hi)))


def percentile(values, p):
    if not values:
        return None
    v = sorted(values)
    return v[min(len(v) - 1, int(p / 100.0 * len(v)))]


def run_case(build, scene, size, motion, link, policy, seconds, hold, target_hz, tmp, start, scene_size):
    name = f"{scene}-{size}-{motion}-{link}-{policy}"
    path = os.path.join(tmp, name + ".json")
    with open(path, "w") as f:
        json.dump(script(start, motion, seconds, hold, scene_size), f)
    out = os.path.join(tmp, name)
    args = [interact(build), "--scene", scene, "--headless", "--size", size, "--script", path, "--out", out,
            "--realtime", "--measure-error", "--stats-only", "--max-spp", "1"]
    if policy == "before":
        args += ["--target-hz", "0", "--no-predict"]
    else:
        args += ["--target-hz", str(target_hz)]
        if policy == "no_predict":
            args += ["--no-predict"]
    pre = None
    if link in ("tcp", "shm"):
        port = free_port()
        pre_args = ["taskset", "-c", "0", f"{build}/precompute_node/precompute_node", "--scene", scene, "--listen",
                    f"tcp://127.0.0.1:{port}", "--threads", "1"]
        args += ["--connect", f"tcp://127.0.0.1:{port}", "--threads", "1"]
        if link == "shm":
            ring = f"/splitray-nav-{os.getpid()}-{port}"
            pre_args += ["--shm", ring]
            args += ["--shm", ring]
        pre = subprocess.Popen(pre_args, stderr=open(os.path.join(tmp, name + ".precompute.log"), "w"))
        args = ["taskset", "-c", "1"] + args
        time.sleep(0.5)
    try:
        subprocess.run(args, check=True, stderr=subprocess.DEVNULL, timeout=1200)
    finally:
        if pre:
            pre.send_signal(signal.SIGTERM)
            try:
                pre.wait(10)
            except subprocess.TimeoutExpired:
                pre.kill()
    with open(os.path.join(out, "stats.json")) as f:
        stats = json.load(f)
    frames = stats["frames"]
    begin_ms, motion_ms = 1000.0 * LEAD_IN_S, 1000.0 * (LEAD_IN_S + seconds)
    moving = [f for f in frames if begin_ms <= f["t_ms"] < motion_ms]
    budget_ms = 1000.0 / target_hz
    times = [f["render_ms"] for f in moving]
    db = [f["psnr_db"] for f in moving if f.get("psnr_db") is not None]
    exact = sum(1 for f in moving if f.get("exact"))
    turns = [f["warp_turn_deg"] for f in moving if f["mode"] == "warped"]
    moves = [f["warp_move"] for f in moving if f["mode"] == "warped"]
    modes = {}
    for f in moving:
        key = f["mode"] + (f" 1/{f['nav_scale']}" if f.get("nav_scale", 1) > 1 else "")
        modes[key] = modes.get(key, 0) + 1
    first_exact = next((f for f in frames if f["t_ms"] >= motion_ms and f.get("exact")), None)
    return {
        "case": name,
        "scene": scene, "size": size, "motion": motion, "link": link, "policy": policy,
        "rate_hz": len(moving) / seconds,
        "frame_ms": {"p50": percentile(times, 50), "p95": percentile(times, 95), "max": max(times) if times else None},
        "frames_over_twice_budget": sum(1 for t in times if t > 2 * budget_ms),
        "psnr_db": {"min": min(db) if db else None, "p5": percentile(db, 5), "median": percentile(db, 50),
                    "frames_exact": exact, "frames_measured": len(db)},
        "modes": modes,
        "warp_turn_deg": {"median": percentile(turns, 50), "max": max(turns) if turns else None},
        "warp_move": {"median": percentile(moves, 50), "max": max(moves) if moves else None},
        "stop_to_exact_ms": (first_exact["t_ms"] + first_exact["render_ms"] - motion_ms) if first_exact else None,
        # Of that, the wait before the exact frame's precompute began (its age is its
        # precompute and transfer): what a precompute still in flight at the stop adds.
        "stop_to_precompute_ms": (first_exact["t_ms"] + first_exact["render_ms"] - motion_ms -
                                  first_exact["frame_age_ms"]) if first_exact and "frame_age_ms" in first_exact else None,
    }


def window_rate(build, scene, size, policy, tmp):
    """The window's rate under Xvfb (embedded, both cores) while an input script orbits:
    middle drags of 300 pixels in 30 steps (0.3 degrees a pixel: 3 degrees a frame)."""
    import shutil
    xvfb = shutil.which("xvfb-run")
    if not xvfb:
        return None
    events = [{"wait": 5}] + [{"drag": {"from": [200, 150], "to": [500, 150], "steps": 30, "button": "middle"}}] * 6
    path = os.path.join(tmp, f"window-{scene}-{size}-{policy}.json")
    with open(path, "w") as f:
        json.dump({"events": events}, f)
    w, h = size.split("x")
    args = [xvfb, "-a", "-s", f"-screen 0 {int(w) + 64}x{int(h) + 64}x24", interact(build), "--scene", scene, "--size",
            size, "--input-script", path, "--auto-exit-after-frames", "5"]
    if policy == "before":
        args += ["--target-hz", "0"]
    out = subprocess.run(args, capture_output=True, text=True, timeout=1200).stdout
    line = next((l for l in out.splitlines() if l.startswith("window: ")), None)
    if not line:
        return None
    # "window: N frames in S s (R Hz) at WxH; ..."
    return {"case": f"window-{scene}-{size}-{policy}", "scene": scene, "size": size, "policy": policy,
            "rate_hz": float(line.split("(")[1].split(" Hz")[0]), "line": line}


def main():
    args = sys.argv[1:]
    if not args or args[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0
    build = args[0]
    scenes, sizes, motions, links = ["demo"], ["640x360"], ["orbit30"], ["tcp"]
    seconds, hold, target_hz, before, no_predict, keep, window = 2.0, 1.5, None, True, False, None, False
    i = 1
    while i < len(args):
        a = args[i]
        if a == "--all":
            scenes, sizes = ["demo", "mirrors"], ["640x360", "1280x720"]
            motions, links, no_predict = ["orbit30", "orbit90", "pan", "dolly", "fly"], ["tcp", "shm", "embedded"], True
            window = True
            i += 1
            continue
        if a in ("--before", "--no-before", "--no-predict-too", "--window"):
            before = (before or a == "--before") and a != "--no-before"
            no_predict = no_predict or a == "--no-predict-too"
            window = window or a == "--window"
            i += 1
            continue
        if i + 1 >= len(args):
            print(f"nav_bench: '{a}' needs a value", file=sys.stderr)
            return 1
        v = args[i + 1]
        if a == "--scenes":
            scenes = v.split(",")
        elif a == "--sizes":
            sizes = v.split(",")
        elif a == "--motions":
            motions = v.split(",")
        elif a == "--links":
            links = v.split(",")
        elif a == "--seconds":
            seconds = float(v)
        elif a == "--hold":
            hold = float(v)
        elif a == "--target-hz":
            target_hz = float(v)
        elif a == "--keep":
            keep = v
        else:
            print(f"nav_bench: unknown option '{a}'", file=sys.stderr)
            return 1
        i += 2
    results = []
    with tempfile.TemporaryDirectory() as scratch:
        tmp = keep or scratch
        os.makedirs(tmp, exist_ok=True)
        for scene in scenes:
            for size in sizes:
                start, scene_size = start_camera(build, scene, size, tmp)
                # The targets: 30 Hz at 1280x720, 60 Hz at 640x360.
                hz = target_hz or (60.0 if size == "640x360" else 30.0)
                for motion in motions:
                    for link in links:
                        policies = ["now"] + (["no_predict"] if no_predict and link != "embedded" else []) + \
                                   (["before"] if before else [])
                        for policy in policies:
                            r = run_case(build, scene, size, motion, link, policy, seconds, hold, hz, tmp, start,
                                         scene_size)
                            r["target_hz"] = hz
                            results.append(r)
                            print(f"nav_bench: {r['case']}: {r['rate_hz']:.1f} Hz, PSNR min "
                                  f"{r['psnr_db']['min']}, stop to exact {r['stop_to_exact_ms']} ms",
                                  file=sys.stderr)
        windows = []
        if window:
            for scene in scenes:
                for size in sizes:
                    for policy in ("now", "before"):
                        r = window_rate(build, scene, size, policy, tmp)
                        if r:
                            windows.append(r)
                            print(f"nav_bench: {r['case']}: {r['rate_hz']:.1f} Hz", file=sys.stderr)
    print(json.dumps({"benchmark": "nav_bench", "seconds": seconds, "hold": hold, "results": results,
                      "window": windows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
