// What a hostile or careless user does, run for real: a user's file given as a socket
// path, two nodes on one name, a stop in the middle of a script, a full disk, a peer that
// announces a huge message, a view too big for a frame, output names that cannot be
// written. Each test fails on the code before the hardening it checks (docs/reliability.md).
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/image.h"
#include "protocol/messages.h"
#include "core/scene_builders.h"
#include "core/scene_io.h"
#include "tests/test_util.h"
#include "protocol/zmq_link.h"

namespace splitray {
namespace {

namespace fs = std::filesystem;

using test::demo_limits;
using test::handshake;
using test::kInteract;
using test::kPrecompute;
using test::one_line;

// Waits (bounded) until `node` has logged `needle`, or has exited.
bool wait_for_log(test::Background& node, const std::string& needle, double seconds = 60.0) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < deadline) {
    if (node.err().find(needle) != std::string::npos) return true;
    if (!node.running()) return node.err().find(needle) != std::string::npos;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

void stop_node(test::Background& node) {
  node.signal(SIGTERM);
  EXPECT_EQ(node.wait(30.0), 0) << node.err();
}

std::size_t count(const std::string& text, const std::string& needle) {
  std::size_t n = 0;
  for (auto at = text.find(needle); at != std::string::npos; at = text.find(needle, at + 1)) ++n;
  return n;
}

std::vector<std::string> partial_files(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.path().filename().string().find(".partial-") != std::string::npos) out.push_back(e.path().string());
  return out;
}

// --- Data loss ---

TEST(Hardening, ListeningOnARegularFileRefusesAndKeepsTheFile) {
  test::TempDir tmp;
  const std::string file = tmp.file("notes.txt");
  test::write_text(file, "a user's work\n");
  const auto pre = test::run_process({kPrecompute, "--listen", "ipc://" + file}, {}, 60.0);
  EXPECT_NE(pre.exit_code, 0);
  EXPECT_TRUE(one_line(pre.err)) << pre.err;
  EXPECT_NE(pre.err.find("not a socket"), std::string::npos) << pre.err;
  EXPECT_EQ(test::read_text(file), "a user's work\n");
  // A wall's state owner binds its bus the same way.
  const auto owner = test::run_process(
      {kInteract, "--wall", test::kCave3Wall, "--publish", "ipc://" + file, "--size", "16x16"}, {}, 60.0);
  EXPECT_NE(owner.exit_code, 0);
  EXPECT_TRUE(one_line(owner.err)) << owner.err;
  EXPECT_NE(owner.err.find("not a socket"), std::string::npos) << owner.err;
  EXPECT_EQ(test::read_text(file), "a user's work\n");
}

TEST(Hardening, SigtermToAScriptWritesWhatWasDone) {
  test::TempDir tmp;
  nlohmann::json frames = nlohmann::json::array({{{"select", {"door"}}}});
  for (int i = 0; i < 5000; ++i) frames.push_back(nlohmann::json::object());
  test::write_text(tmp.file("s.json"), nlohmann::json{{"frames", frames}}.dump());
  const std::string out = tmp.file("o");
  test::Background node({kInteract, "--headless", "--size", "32x18", "--script", tmp.file("s.json"), "--out", out,
                         "--min-frame-ms", "10"});
  for (int i = 0; i < 3000 && node.running() && !fs::exists(out + "/frame_0003.exr"); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_TRUE(node.running()) << node.err();
  node.signal(SIGTERM);
  ASSERT_EQ(node.wait(60.0), 0) << node.err();
  ASSERT_TRUE(fs::exists(out + "/stats.json")) << node.err();
  const auto stats = nlohmann::json::parse(test::read_text(out + "/stats.json"));
  std::size_t exr = 0;
  for (const auto& e : fs::directory_iterator(out)) exr += e.path().extension() == ".exr";
  EXPECT_GE(stats["frames"].size(), 4u);
  EXPECT_LT(stats["frames"].size(), frames.size());
  EXPECT_EQ(stats["frames"].size(), exr);
  EXPECT_EQ(stats["stopped"]["by"], "SIGTERM");
  EXPECT_EQ(stats["stopped"]["frames_planned"], frames.size());
  EXPECT_TRUE(partial_files(out).empty());
}

// stats.json is written as the frames go (memory flat in their number), under a temporary
// name until the document is whole.
TEST(Hardening, StatsStreamWhileTheScriptRuns) {
  test::TempDir tmp;
  nlohmann::json frames = nlohmann::json::array();
  for (int i = 0; i < 1500; ++i) frames.push_back(nlohmann::json::object());
  test::write_text(tmp.file("s.json"), nlohmann::json{{"frames", frames}}.dump());
  const std::string out = tmp.file("o");
  test::Background node({kInteract, "--headless", "--size", "8x8", "--script", tmp.file("s.json"), "--out", out,
                         "--stats-only", "--min-frame-ms", "2"});
  std::uintmax_t grown = 0;
  for (int i = 0; i < 6000 && node.running() && grown < 4096; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    std::error_code ec;
    if (!fs::is_directory(out, ec)) continue;
    for (const auto& f : partial_files(out)) grown = std::max(grown, fs::file_size(f, ec));
  }
  EXPECT_GE(grown, 4096u) << "no stats written while the frames went";
  ASSERT_EQ(node.wait(120.0), 0) << node.err();
  const auto stats = nlohmann::json::parse(test::read_text(out + "/stats.json"));
  EXPECT_EQ(stats["frames"].size(), frames.size());
  EXPECT_EQ(stats["frames"].back()["frame"], frames.size() - 1);
  EXPECT_TRUE(partial_files(out).empty());
}

// The peak resident set of a scripted run of `frames` empty frames, sampled while it runs.
long script_peak_kib(const test::TempDir& tmp, int frames) {
  const std::string script = tmp.file("flat" + std::to_string(frames) + ".json");
  std::string text = "{\"frames\": [{}";
  for (int i = 1; i < frames; ++i) text += ", {}";
  test::write_text(script, text + "]}");
  test::Background node({kInteract, "--headless", "--size", "8x8", "--script", script, "--out",
                         tmp.file("flat" + std::to_string(frames)), "--stats-only"});
  long peak = -1;
  while (node.running()) {
    peak = std::max(peak, test::peak_rss_kib(node.pid()));
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  EXPECT_EQ(node.wait(1.0), 0) << node.err();
  return peak;
}

// Neither the script nor the stats are held whole: 25 times the frames, about the same
// memory (it took 783 MB for 100k frames, 15 MB now). A sanitizer's allocator keeps freed
// memory in quarantine, which breaks the comparison by design (as for the chaos soak).
TEST(Hardening, MemoryStaysFlatInTheNumberOfFrames) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "a sanitizer's allocator keeps freed memory; the release run checks this";
#endif
  test::TempDir tmp;
  const long small = script_peak_kib(tmp, 2000), big = script_peak_kib(tmp, 50000);
  ASSERT_GT(small, 0);
  ASSERT_GT(big, 0);
  EXPECT_LT(big - small, 16 * 1024) << "2000 frames: " << small << " KiB, 50000 frames: " << big << " KiB";
}

// Runs `argv` in a mount namespace with a tmpfs of `size` (e.g. "40k") on `mount`, then copies
// what is there to `copy`. Exit 99: no tmpfs could be mounted here.
test::ProcessResult run_on_small_disk(const std::string& size, const std::string& mount, const std::string& copy,
                                      const std::vector<std::string>& argv) {
  fs::create_directories(mount);
  fs::create_directories(copy);
  std::vector<std::string> cmd = {
      "/usr/bin/unshare", "-rm", "/bin/sh", "-c",
      "m=$1; c=$2; shift 2; mount -t tmpfs -o size=" + size +
          " tmpfs \"$m\" 2>/dev/null || exit 99; \"$@\"; rc=$?; cp -a \"$m\"/. \"$c\"/; exit $rc",
      "sh", mount, copy};
  cmd.insert(cmd.end(), argv.begin(), argv.end());
  return test::run_process(cmd, {}, 120.0);
}

TEST(Hardening, AFullDiskLeavesEachFileWholeOrAbsent) {
  test::TempDir tmp;
  if (!fs::exists("/usr/bin/unshare")) GTEST_SKIP() << "no unshare: no small tmpfs to fill";
  nlohmann::json frames = nlohmann::json::array({{{"select", {"door"}}}});
  for (int i = 0; i < 40; ++i) frames.push_back(nlohmann::json::object());
  test::write_text(tmp.file("s.json"), nlohmann::json{{"frames", frames}}.dump());
  // Frames of about 10 KB each into 48 KB: some fit, then the disk is full.
  const auto r = run_on_small_disk("48k", tmp.file("m"), tmp.file("c"),
                                   {kInteract, "--headless", "--size", "48x48", "--script", tmp.file("s.json"),
                                    "--out", tmp.file("m") + "/o"});
  if (r.exit_code == 99) GTEST_SKIP() << "cannot mount a tmpfs here (needs user namespaces or root)";
  EXPECT_NE(r.exit_code, 0) << r.err;
  EXPECT_TRUE(one_line(r.err)) << r.err;
  EXPECT_NE(r.err.find("No space"), std::string::npos) << r.err;
  int whole = 0;
  for (const auto& e : fs::directory_iterator(tmp.file("c") + "/o")) {
    if (e.path().extension() != ".exr") continue;
    EXPECT_NO_THROW(read_exr(e.path().string())) << e.path();
    ++whole;
  }
  EXPECT_GT(whole, 0);
  EXPECT_TRUE(partial_files(tmp.file("c")).empty());
  if (fs::exists(tmp.file("c") + "/o/stats.json")) {
    EXPECT_TRUE(nlohmann::json::accept(test::read_text(tmp.file("c") + "/o/stats.json")));
  }

  // A still (PNG) and a glTF export bigger than the disk: absent, not cut off.
  const auto png = run_on_small_disk("8k", tmp.file("m2"), tmp.file("c2"),
                                     {kInteract, "--headless", "--size", "160x120", "--out", tmp.file("m2") + "/x.png"});
  EXPECT_NE(png.exit_code, 0) << png.err;
  EXPECT_TRUE(one_line(png.err)) << png.err;
  EXPECT_FALSE(fs::exists(tmp.file("c2") + "/x.png"));
  const auto gltf = run_on_small_disk("8k", tmp.file("m3"), tmp.file("c3"),
                                      {kInteract, "--export-scene", tmp.file("m3") + "/x.gltf"});
  EXPECT_NE(gltf.exit_code, 0) << gltf.err;
  EXPECT_TRUE(one_line(gltf.err)) << gltf.err;
  EXPECT_FALSE(fs::exists(tmp.file("c3") + "/x.gltf"));
  EXPECT_TRUE(partial_files(tmp.path()).empty());
}

// --- Resource limits that agree ---

TEST(Hardening, AHugeMessageIsRefusedBeforeItIsHeld) {
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  test::Background pre({kPrecompute, "--listen", endpoint});
  ASSERT_TRUE(wait_for_log(pre, "listening on")) << pre.err();
  const long before = test::peak_rss_kib(pre.pid());
  {
    protocol::DealerLink raw(endpoint);
    ASSERT_TRUE(handshake(raw)) << pre.err();
    // Over the limit by half: held whole, it would show in the node's peak memory.
    raw.send(std::vector<std::uint8_t>(protocol::kMaxMessageBytes + protocol::kMaxMessageBytes / 2, 0x5a));
    // On the same connection, after it: answered only once the big one was dealt with
    // (read whole and dropped, or the connection refused and made again).
    ASSERT_TRUE(handshake(raw)) << pre.err();
  }
  const long peak = test::peak_rss_kib(pre.pid());
  RecordProperty("peak_growth_kib", static_cast<int>(peak - before));
  EXPECT_LT(peak - before, static_cast<long>(protocol::kMaxMessageBytes >> 10) / 2)
      << "peak " << peak << " KiB, before " << before << " KiB";
  ASSERT_TRUE(pre.running()) << pre.err();
  stop_node(pre);
}

TEST(Hardening, AViewTooBigForAFrameIsRefusedWhenItArrives) {
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  test::Background pre({kPrecompute, "--listen", endpoint});
  const SceneDesc demo = demo_scene();
  protocol::DealerLink raw(endpoint);
  ASSERT_TRUE(handshake(raw)) << pre.err();
  // 4096x4096 at depth 1: some 680 MiB a frame uncompressed, over the message limit;
  // within the memory a precompute node holds, so only the frame's size refuses it.
  protocol::ViewStateMsg big;
  big.views.push_back({0, demo.camera, 4096, 4096});
  big.depth = 1;
  for (const auto& o : demo.objects) big.transforms.push_back(o.transform);
  ASSERT_GT(protocol::frame_bytes(4096, 4096, 1, static_cast<int>(demo.lights.size())), protocol::kMaxMessageBytes);
  std::string refusal;
  int states = 0;
  for (int attempt = 0; attempt < 400 && refusal.empty(); ++attempt) {
    big.version = ++states;  // a new state each time, as a moving camera sends
    raw.send(protocol::encode(big));
    for (auto r = raw.receive(std::chrono::milliseconds(20)); r; r = raw.receive(std::chrono::milliseconds(0))) {
      const auto msg = protocol::decode(r->bytes, demo_limits());
      ASSERT_FALSE(std::holds_alternative<protocol::FrameMsg>(msg)) << "a frame was computed";
      if (const auto* e = std::get_if<protocol::ErrorMsg>(&msg)) refusal = e->message;
    }
  }
  EXPECT_NE(refusal.find("a message may hold"), std::string::npos) << refusal << "\n" << pre.err();
  // More states of the same kind: counted, not logged.
  for (int i = 0; i < 5; ++i) {
    big.version = ++states;
    raw.send(protocol::encode(big));
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_TRUE(handshake(raw));  // the node is still answering, and has read the states before
  stop_node(pre);
  EXPECT_EQ(count(pre.err(), "refused a peer"), 1u) << pre.err();
  EXPECT_NE(pre.err().find("more times (view_state)"), std::string::npos) << pre.err();
  EXPECT_NE(pre.err().find("(0 frames computed"), std::string::npos) << pre.err();
}

TEST(Hardening, ARenderTooBigForMemoryIsRefusedAtStart) {
  test::TempDir tmp;
  const auto r = test::run_process(
      {kInteract, "--headless", "--size", "4096x4096", "--max-memory", "100", "--out", tmp.file("big.png")}, {}, 60.0);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(one_line(r.err)) << r.err;
  EXPECT_NE(r.err.find("needs about"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--max-memory"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.file("big.png")));
}

TEST(Hardening, OutputNamesAreCheckedBeforeAnyWork) {
  test::TempDir tmp;
  // A scene that does not exist: the output's name is refused first, before any loading.
  const std::string missing = tmp.file("missing.gltf");
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--scene", missing, "--headless", "--out", tmp.file("x.jpg")}, "x.jpg: unknown image format"},
      {{"--scene", missing, "--export-scene", tmp.file("x.obj")}, "x.obj: the scene is written as glTF"},
      {{"--scene", missing, "--headless", "--out", tmp.file("x.png"), "--gbuffer-out", tmp.file("g.png")},
       "g.png: --gbuffer-out writes a multi-layer EXR"},
      {{"--scene", missing, "--headless", "--out", tmp.file("x.png"), "--debug-out", tmp.file("d.tif")},
       "d.tif: unknown image format"},
      // Each output's folder exists: else the render (a window session, a wall) is lost at its end.
      {{"--scene", missing, "--headless", "--out", tmp.file("nowhere/x.png")}, "nowhere does not exist"},
      {{"--scene", missing, "--state-out", tmp.file("nowhere/s.json")}, "nowhere does not exist"},
      {{"--scene", missing, "--window-dump", tmp.file("nowhere/w.png")}, "nowhere does not exist"},
      {{"--scene", missing, "--headless", "--out", tmp.file("x.png"), "--gbuffer-out", tmp.file("nowhere/g.exr")},
       "nowhere does not exist"},
      {{"--scene", missing, "--headless", "--out", tmp.file("a_folder.png")}, "a_folder.png: is a folder, not a file"},
      {{"--scene", missing, "--wall", test::kCave3Wall, "--publish", "ipc://" + tmp.file("bus"), "--out",
        tmp.file("a_file")},
       "a_file: --out names a folder here"},
  };
  fs::create_directories(tmp.file("a_folder.png"));
  test::write_text(tmp.file("a_file"), "kept\n");
  for (const auto& [args, want] : cases) {
    std::vector<std::string> argv = {kInteract};
    argv.insert(argv.end(), args.begin(), args.end());
    const auto r = test::run_process(argv, {}, 60.0);
    EXPECT_NE(r.exit_code, 0) << want;
    EXPECT_TRUE(one_line(r.err)) << r.err;
    EXPECT_NE(r.err.find(want), std::string::npos) << r.err;
  }
  // The demo exports fine as .gltf, and nothing was written under the wrong name.
  EXPECT_FALSE(fs::exists(tmp.file("x.obj")));
  EXPECT_FALSE(fs::exists(tmp.file("nowhere")));
  EXPECT_EQ(test::read_text(tmp.file("a_file")), "kept\n");
  EXPECT_EQ(test::run_process({kInteract, "--export-scene", tmp.file("x.gltf")}, {}, 60.0).exit_code, 0);
  EXPECT_NO_THROW(load_scene_file(tmp.file("x.gltf")));
}

// --- Silent misuse ---

TEST(Hardening, ASecondNodeOnOneIpcPathOrRingIsRefused) {
  test::TempDir tmp;
  const std::string shm = "/splitray-hardening-" + std::to_string(::getpid());
  const std::string link = "ipc://" + tmp.file("link");
  test::Background first({kPrecompute, "--listen", link, "--shm", shm});
  ASSERT_TRUE(wait_for_log(first, "listening on")) << first.err();
  struct stat before{};
  ASSERT_EQ(::stat(tmp.file("link").c_str(), &before), 0);
  // The same path: refused, and the first keeps its socket.
  const auto same_path = test::run_process({kPrecompute, "--listen", link}, {}, 60.0);
  EXPECT_NE(same_path.exit_code, 0);
  EXPECT_TRUE(one_line(same_path.err)) << same_path.err;
  EXPECT_NE(same_path.err.find("another process is listening"), std::string::npos) << same_path.err;
  struct stat after{};
  ASSERT_EQ(::stat(tmp.file("link").c_str(), &after), 0);
  EXPECT_EQ(before.st_ino, after.st_ino);
  // The same ring on another link: refused, naming the holder.
  const auto same_ring = test::run_process({kPrecompute, "--listen", "ipc://" + tmp.file("other"), "--shm", shm}, {}, 60.0);
  EXPECT_NE(same_ring.exit_code, 0);
  EXPECT_TRUE(one_line(same_ring.err)) << same_ring.err;
  EXPECT_NE(same_ring.err.find("in use by another precompute node (pid " + std::to_string(first.pid())),
            std::string::npos)
      << same_ring.err;
  EXPECT_TRUE(first.running()) << first.err();
  stop_node(first);
  // Once the first has stopped the name is free again, and its lock is gone with it.
  EXPECT_FALSE(fs::exists("/dev/shm" + shm + ".lock"));
  test::Background again({kPrecompute, "--listen", link, "--shm", shm});
  EXPECT_TRUE(wait_for_log(again, "listening on")) << again.err();
  stop_node(again);
}

TEST(Hardening, BadEndpointsAndRingNamesAreRefusedAtStart) {
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--listen", "tcp://127.0.0.1:99999"}, "port '99999'"},
      {{"--listen", "tcp://127.0.0.1:-1"}, "port '-1'"},
      {{"--shm", "a/b/c"}, "ring name 'a/b/c'"},
      {{"--shm", "/" + std::string(300, 'x')}, "ring name"},
  };
  for (const auto& [args, want] : cases) {
    std::vector<std::string> argv = {kPrecompute, "--listen", "tcp://127.0.0.1:" + std::to_string(test::free_port())};
    argv.insert(argv.end(), args.begin(), args.end());
    test::Background node(argv);
    const int code = node.wait(30.0);  // a node that accepted it would still be running
    EXPECT_NE(code, 0) << want;
    EXPECT_NE(code, -2) << want << ": accepted at start";
    EXPECT_TRUE(one_line(node.err())) << node.err();
    EXPECT_NE(node.err().find(want), std::string::npos) << node.err();
  }
  // The interact node's side of the ring, too.
  test::TempDir tmp;
  const auto r = test::run_process({kInteract, "--headless", "--size", "8x8", "--out", tmp.file("x.png"), "--connect",
                                    "ipc://" + tmp.file("none"), "--shm", "a/b/c"},
                                   {}, 60.0);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(one_line(r.err)) << r.err;
  EXPECT_NE(r.err.find("ring name 'a/b/c'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.file("x.png")));
}

TEST(Hardening, AnyPortListensOnTheOneItLogs) {
  for (const char* any : {"tcp://127.0.0.1:0", "tcp://127.0.0.1:*"}) {
    test::Background pre({kPrecompute, "--listen", any});
    ASSERT_TRUE(wait_for_log(pre, "listening on tcp://127.0.0.1:")) << pre.err();
    const std::string err = pre.err();
    const auto at = err.find("listening on tcp://127.0.0.1:") + std::string("listening on tcp://127.0.0.1:").size();
    const int port = std::atoi(err.c_str() + at);
    EXPECT_GT(port, 0) << err;
    protocol::DealerLink link("tcp://127.0.0.1:" + std::to_string(port));
    EXPECT_TRUE(handshake(link)) << err;
    stop_node(pre);
  }
}

TEST(Hardening, APeerRefusedAgainAndAgainIsLoggedOnceThenCounted) {
  const std::string endpoint = "tcp://127.0.0.1:" + std::to_string(test::free_port());
  test::Background pre({kPrecompute, "--listen", endpoint});
  ASSERT_TRUE(wait_for_log(pre, "listening on")) << pre.err();
  protocol::DealerLink raw(endpoint);
  const auto other_scene = protocol::encode(
      protocol::Hello{protocol::kVersion, protocol::Role::Interact, protocol::scene_hash(demo_scene()) ^ 1, "t"});
  // As an interact node of another scene does: its hello again and again.
  int errors = 0;
  for (int attempt = 0; attempt < 1000 && errors < 8; ++attempt) {
    raw.send(other_scene);
    for (auto r = raw.receive(std::chrono::milliseconds(20)); r; r = raw.receive(std::chrono::milliseconds(0)))
      errors += std::holds_alternative<protocol::ErrorMsg>(protocol::decode(r->bytes, demo_limits()));
  }
  ASSERT_GE(errors, 8) << pre.err();
  stop_node(pre);
  EXPECT_EQ(count(pre.err(), "refused a peer"), 1u) << pre.err();
  EXPECT_NE(pre.err().find("more times (wrong_scene)"), std::string::npos) << pre.err();
}

}  // namespace
}  // namespace splitray
