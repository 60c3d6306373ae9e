#!/usr/bin/env python3
"""A protocol client in Python, from protocol/README.md and the schema alone (flatc
--python): it decodes the README's conformance bytes, then starts a precompute node, says
hello, sends a view state, grants one credit and decodes the frame that comes back. Exits
non-zero, with a line saying why, on anything unexpected.

usage: python_client.py PRECOMPUTE_NODE GENERATED_PYTHON_DIR PROTOCOL_README
"""
import signal
import struct
import subprocess
import sys
import tempfile
import time

import flatbuffers
import zmq

# protocol/messages.h kVersion: peers of another version refuse each other.
PROTOCOL_VERSION = 7


def fail(why):
    print(f"python_client: {why}", file=sys.stderr)
    sys.exit(1)


def conformance_blocks(readme):
    """The hex blocks after each "<!-- conformance: NAME -->" line, as bytes."""
    blocks, name = {}, None
    for line in open(readme):
        if line.startswith("<!-- conformance: "):
            name = line.split(": ", 1)[1].split(" ")[0]
            blocks[name] = bytearray()
        elif name and line.startswith("    "):
            blocks[name] += bytes.fromhex(line)
        elif name and line.strip() and blocks[name]:
            name = None
    return blocks


def check_conformance(readme):
    from splitray.wire import Body, Frame, Hello, Message, Role, Vec3, ViewState
    blocks = conformance_blocks(readme)
    for name in ("Hello", "ViewState", "Frame"):
        if name not in blocks:
            fail(f"the README has no conformance bytes for {name}")
        msg = Message.Message.GetRootAs(bytes(blocks[name]), 0)
        if not Message.Message.MessageBufferHasIdentifier(bytes(blocks[name]), 0):
            fail(f"conformance {name}: no SRAY identifier")
        if msg.BodyType() != getattr(Body.Body, name):
            fail(f"conformance {name}: body type {msg.BodyType()}")
        table = getattr({"Hello": Hello, "ViewState": ViewState, "Frame": Frame}[name], name)()
        table.Init(msg.Body().Bytes, msg.Body().Pos)
        if name == "Hello":
            ok = (table.ProtocolVersion(), table.Role(), table.SceneHash(), table.Name()) == \
                (PROTOCOL_VERSION, Role.Role.Interact, 0x0123456789ABCDEF, b"client")
        elif name == "ViewState":
            cam = table.Views(0).Camera()
            ok = (table.Version(), table.ViewsLength(), table.Views(0).Width(), table.Views(0).Height(),
                  cam.Eye(Vec3.Vec3()).Z(), cam.FovDeg(), cam.OffAxis(), table.SelectionLength(), table.TransformsLength(),
                  table.Depth()) == (1, 1, 2, 1, 5.0, 45.0, False, 0, 1, 0)
        else:
            layers = {table.Layers(i).Name().decode(): table.Layers(i) for i in range(table.LayersLength())}
            radiance = struct.unpack("<6f", bytes(layers["radiance"].Data(j) for j in range(24)))
            primary_t = struct.unpack("<2f", bytes(layers["primary_t"].Data(j) for j in range(8)))
            ok = (table.StateVersion(), table.Width(), table.Height(), table.Depth(), table.Nodes(),
                  table.LightCount(), table.ComputeMs(), table.SentNs(), len(layers)) == \
                (1, 2, 1, 0, 2, 0, 1.5, 1000, 9) and radiance == (0.5, 0.25, 1.0, 0.0, 0.0, 0.0) and \
                primary_t == (2.0, float("inf"))
        if not ok:
            fail(f"conformance {name}: the fields are not the README's")


def main():
    node, generated, readme = sys.argv[1], sys.argv[2], sys.argv[3]
    sys.path.insert(0, generated)
    from splitray.wire import (Body, Camera, Credit, Frame, Hello, Layer, Mat4, Message, Role, Vec3, View,
                               ViewState)
    check_conformance(readme)

    out = subprocess.run([node, "--scene", "demo", "--scene-hash"], capture_output=True, text=True, check=True)
    scene_hash, objects = out.stdout.split()
    scene_hash, objects = int(scene_hash, 16), int(objects)

    def message(body_type, build_body):
        b = flatbuffers.Builder(1024)
        body = build_body(b)
        Message.Start(b)
        Message.AddBodyType(b, body_type)
        Message.AddBody(b, body)
        b.Finish(Message.End(b), file_identifier=b"SRAY")
        return bytes(b.Output())

    def hello(b):
        name = b.CreateString("python")
        Hello.Start(b)
        Hello.AddProtocolVersion(b, PROTOCOL_VERSION)
        Hello.AddRole(b, Role.Role.Interact)
        Hello.AddSceneHash(b, scene_hash)
        Hello.AddName(b, name)
        return Hello.End(b)

    def view_state(b):
        View.Start(b)
        View.AddId(b, 0)
        View.AddCamera(b, Camera.CreateCamera(b, 4.8, 3.0, 7.6, 0.0, 0.9, 0.0, 0.0, 1.0, 0.0, 45.0,
                                                 False, 0, 0, 0, 0, 0, 0, 0, 0, 0))
        View.AddWidth(b, 64)
        View.AddHeight(b, 36)
        view = View.End(b)
        ViewState.StartViewsVector(b, 1)
        b.PrependUOffsetTRelative(view)
        views = b.EndVector()
        ViewState.StartSelectionVector(b, 0)
        selection = b.EndVector()
        # Identity transforms: the precompute node puts every object there.
        ViewState.StartTransformsVector(b, objects)
        for _ in range(objects):
            Mat4.CreateMat4(b, [1.0 if r == c else 0.0 for c in range(4) for r in range(4)])
        transforms = b.EndVector()
        ViewState.Start(b)
        ViewState.AddVersion(b, 1)
        ViewState.AddViews(b, views)
        ViewState.AddSelection(b, selection)
        ViewState.AddTransforms(b, transforms)
        ViewState.AddDepth(b, 1)
        return ViewState.End(b)

    def credit(b):
        Credit.Start(b)
        Credit.AddFrames(b, 1)
        return Credit.End(b)

    with tempfile.TemporaryDirectory() as tmp:
        endpoint = f"ipc://{tmp}/link"
        pre = subprocess.Popen([node, "--scene", "demo", "--listen", endpoint, "--compression", "none"],
                               stderr=subprocess.DEVNULL)
        ctx = zmq.Context()
        sock = ctx.socket(zmq.DEALER)
        sock.setsockopt(zmq.LINGER, 0)
        sock.connect(endpoint)
        try:
            deadline = time.time() + 60
            got_hello = False
            frame = None
            last_hello = 0.0
            while time.time() < deadline and frame is None:
                if not got_hello and time.time() - last_hello > 0.25:
                    sock.send(message(Body.Body.Hello, hello))
                    last_hello = time.time()
                if not sock.poll(50):
                    continue
                data = sock.recv()
                msg = Message.Message.GetRootAs(data, 0)
                kind = msg.BodyType()
                if kind == Body.Body.Hello and not got_hello:
                    h = Hello.Hello()
                    h.Init(msg.Body().Bytes, msg.Body().Pos)
                    if h.ProtocolVersion() != PROTOCOL_VERSION or h.SceneHash() != scene_hash:
                        fail("the precompute node speaks another version or scene")
                    got_hello = True
                    sock.send(message(Body.Body.ViewState, view_state))
                    sock.send(message(Body.Body.Credit, credit))
                elif kind == Body.Body.Frame:
                    frame = Frame.Frame()
                    frame.Init(msg.Body().Bytes, msg.Body().Pos)
            if frame is None:
                fail("no frame within 60 s")
            w, h = 64, 36
            pixels, nodes = w * h, frame.Nodes()
            if (frame.StateVersion(), frame.Width(), frame.Height(), frame.Depth()) != (1, w, h, 1):
                fail("the frame is not for the state sent")
            # Depth 1: between one node a pixel (its primary) and three (a full tree).
            if not pixels <= nodes <= 3 * pixels:
                fail(f"{nodes} nodes for {pixels} pixels at depth 1")
            layers = {}
            for i in range(frame.LayersLength()):
                layer = frame.Layers(i)
                layers[layer.Name().decode()] = layer
            tiles_x, tiles_y = (w + 15) // 16, (h + 15) // 16
            tiles = tiles_x * tiles_y
            sizes = {"radiance": 12 * pixels, "primary_t": 4 * pixels, "tile_start": 4 * (tiles + 1),
                     "object": 2 * nodes, "visible": 2 * nodes, "children": nodes,
                     "dir_oct": 4 * (nodes - pixels), "t_half": 2 * (nodes - pixels)}
            data = {}
            for name, size in sizes.items():
                layer = layers.get(name)
                if layer is None or layer.RawBytes() != size or layer.DataLength() != size:
                    fail(f"layer {name} missing or of the wrong size")
                data[name] = bytes(layer.Data(j) for j in range(size))
            # Each tile's trees, depth-first, from its start to the next tile's.
            start = struct.unpack(f"<{tiles + 1}I", data["tile_start"])
            children = data["children"]
            if start[0] != 0 or start[-1] != nodes:
                fail("the tile starts do not run from 0 to the node count")
            for t in range(tiles):
                tx, ty = t % tiles_x, t // tiles_x
                count = (min(w, tx * 16 + 16) - tx * 16) * (min(h, ty * 16 + 16) - ty * 16)
                node = start[t]
                for _ in range(count):
                    pending = 1
                    while pending:
                        pending += bin(children[node]).count("1") - 1
                        node += 1
                if node != start[t + 1]:
                    fail(f"tile {t}'s trees end at node {node}, not {start[t + 1]}")
            radiance = struct.unpack(f"<{pixels * 3}f", data["radiance"])
            if not all(0.0 <= v < 100.0 for v in radiance) or max(radiance) <= 0.0:
                fail("radiance out of range")
            print(f"python_client: frame {frame.Width()}x{frame.Height()} with {len(layers)} layers decoded")
        finally:
            sock.close()
            ctx.term()
            pre.send_signal(signal.SIGTERM)
            try:
                pre.wait(10)
            except subprocess.TimeoutExpired:
                pre.kill()


if __name__ == "__main__":
    main()
