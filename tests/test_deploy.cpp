// The launcher as an operator runs it: configs in, nodes started, everything stopped.
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/test_util.h"

namespace splitray {
namespace {

using test::kLaunch;
const std::string kBin = SPLITRAY_BINARY_DIR;

test::ProcessResult launch(std::vector<std::string> args) {
  args.insert(args.begin(), {"/usr/bin/python3", kLaunch});
  return test::run_process(args, {}, 120.0);
}

TEST(Deploy, WorkstationRunsBothNodesOverSharedMemory) {
  test::TempDir tmp;
  const std::string shm = "/splitray-deploy-" + std::to_string(::getpid());
  nlohmann::json cfg = {
      {"mode", "workstation"},
      {"scene", "demo"},
      {"bin", kBin},
      {"precompute", {{"listen", "ipc://" + tmp.file("link")}, {"shm", shm}, {"cores", {0}}}},
      {"interact", {{"connect", "ipc://" + tmp.file("link")}, {"shm", shm}, {"cores", {1}}}}};
  test::write_text(tmp.file("ws.json"), cfg.dump());
  nlohmann::json frames = nlohmann::json::array({{{"select", {"door"}}}});
  // Some 3 s of frames: enough for the precompute node to start, load the scene and send,
  // also under a sanitizer on a loaded machine.
  for (int i = 0; i < 100; ++i) frames.push_back(nlohmann::json::object());
  test::write_text(tmp.file("s.json"), nlohmann::json{{"frames", frames}}.dump());
  const auto r = launch({tmp.file("ws.json"), "--", "--headless", "--size", "64x36", "--script", tmp.file("s.json"),
                         "--out", tmp.file("o"), "--min-frame-ms", "30", "--max-spp", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto stats = nlohmann::json::parse(test::read_text(tmp.file("o") + "/stats.json"));
  int shm_frames = 0;
  for (const auto& f : stats["frames"]) shm_frames += f["source"] == "shm";
  EXPECT_GT(shm_frames, 5) << stats.dump();
  EXPECT_NE(r.err.find("precompute node stopped"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists("/dev/shm" + shm));
}

TEST(Deploy, SigtermStopsEverythingItStarted) {
  test::TempDir tmp;
  nlohmann::json cfg = {{"mode", "precompute"}, {"bin", kBin}, {"precompute", {{"listen", "ipc://" + tmp.file("l")}}}};
  test::write_text(tmp.file("p.json"), cfg.dump());
  test::Background launcher({"/usr/bin/python3", kLaunch, tmp.file("p.json")});
  int pid = 0;
  for (int i = 0; i < 300 && pid == 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const std::string err = launcher.err();
    const auto at = err.find("(pid ");
    if (at != std::string::npos) pid = std::stoi(err.substr(at + 5));
  }
  ASSERT_GT(pid, 0) << launcher.err();
  EXPECT_EQ(::kill(pid, 0), 0);
  launcher.signal(SIGTERM);
  EXPECT_EQ(launcher.wait(20.0), 0) << launcher.err();
  // The node it started is gone (reaped by the launcher).
  EXPECT_NE(::kill(pid, 0), 0);
}

TEST(Deploy, ABadConfigIsOneLine) {
  test::TempDir tmp;
  const std::vector<std::string> bad = {
      "{not json",
      R"({"mode": "wall"})",
      R"({"mode": "workstation", "precompute": {"listen": "ipc:///tmp/x"}})",
      R"({"mode": "embedded", "interact": {"cores": "one"}})",
      R"({"mode": "embedded", "colour": "red"})",
      R"({"mode": "workstation", "precompute": {"listen": "ipc:///a", "shm": "/a", "cores": [0]},
          "interact": {"connect": "ipc:///a", "shm": "/a", "cores": [0]}})",
  };
  for (std::size_t i = 0; i < bad.size(); ++i) {
    const std::string path = tmp.file("bad" + std::to_string(i) + ".json");
    test::write_text(path, bad[i]);
    const auto r = launch({path});
    EXPECT_EQ(r.exit_code, 2) << bad[i];
    EXPECT_EQ(r.err.rfind("splitray-launch: " + path + ": ", 0), 0u) << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  }
  EXPECT_EQ(launch({tmp.file("missing.json")}).exit_code, 2);
}

// The default an operator starts with: one interact node doing its own precompute.
TEST(Deploy, EmbeddedRunsOneInteractNode) {
  test::TempDir tmp;
  test::write_text(tmp.file("e.json"), nlohmann::json{{"mode", "embedded"}, {"bin", kBin}}.dump());
  test::write_text(tmp.file("s.json"), R"({"frames": [{"select": ["door"]}, {}]})");
  const auto r = launch({tmp.file("e.json"), "--", "--headless", "--size", "64x36", "--script", tmp.file("s.json"),
                         "--out", tmp.file("o"), "--max-spp", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto stats = nlohmann::json::parse(test::read_text(tmp.file("o") + "/stats.json"));
  ASSERT_EQ(stats["frames"].size(), 2u);
  EXPECT_EQ(stats["frames"][1]["mode"], "split");
  EXPECT_EQ(stats["frames"][1]["source"], "self");
}

// Every config shipped in deploy/configs is one the launcher takes, as it is.
TEST(Deploy, ShippedConfigsAreValid) {
  int configs = 0;
  for (const auto& entry : std::filesystem::directory_iterator(std::string(SPLITRAY_SOURCE_DIR) + "/deploy/configs")) {
    const std::string path = entry.path().string();
    if (!path.ends_with(".json") || path.ends_with(".wall.json") || path.ends_with(".script.json")) continue;
    ++configs;
    // From the repository's root, as deploy/README.md runs them (their paths are from there).
    const auto r = test::run_process({"/usr/bin/python3", kLaunch, path, "--bin", kBin, "--check"}, {}, 60.0,
                                     SPLITRAY_SOURCE_DIR);
    EXPECT_EQ(r.exit_code, 0) << path << ": " << r.err;
    EXPECT_NE(r.out.find(": ok, starts "), std::string::npos) << r.out;
  }
  EXPECT_GE(configs, 5);
}

// --check needs no binaries, and prints each node's command; a wall's files are found
// beside the config, wherever the launcher runs.
TEST(Deploy, CheckNeedsNoBinariesAndSaysWhatItWouldRun) {
  test::TempDir tmp;
  const auto r = test::run_process({"/usr/bin/python3", kLaunch, std::string(SPLITRAY_SOURCE_DIR) + "/deploy/configs/wall-cave3.json",
                                    "--bin", tmp.file("nothing-built"), "--check"},
                                   {}, 60.0, tmp.path().string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("ok, starts 9 nodes"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("state owner: " + tmp.file("nothing-built") + "/interact_node/interact_node"), std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("/deploy/configs/cave3.wall.json"), std::string::npos) << r.out;
}

TEST(Deploy, ABadWallConfigIsOneLine) {
  test::TempDir tmp;
  test::write_text(tmp.file("w.json"), R"({"stereo": {}, "screens": [{"name": "front", "lower_left": [-1, 0, 0],
    "lower_right": [1, 0, 0], "upper_left": [-1, 1, 0]}], "head": {"position": [0, 0.5, 2]}})");
  const std::string wall = tmp.file("w.json");
  const std::vector<std::pair<nlohmann::json, std::string>> bad = {
      {{{"mode", "wall"}, {"wall", wall}, {"views", nlohmann::json::object()}}, "needs 'owner'"},
      {{{"mode", "wall"}, {"wall", wall}, {"views", nlohmann::json::object()}, {"owner", {{"publish", "tcp://127.0.0.1:1"}}},
        {"precompute", {{{"listen", "tcp://127.0.0.1:2"}, {"views", {"front.left", "front.centre"}}}}}},
       "a view 'front.centre' that the wall has not"},
      {{{"mode", "wall"}, {"wall", wall}, {"views", nlohmann::json::object()}, {"owner", {{"publish", "tcp://127.0.0.1:1"}}},
        {"precompute", {{{"listen", "tcp://127.0.0.1:2"}, {"views", {"front.left"}}}}}},
       "no precompute node serves front.right"},
      {{{"mode", "wall"}, {"wall", wall}, {"views", nlohmann::json::object()}, {"owner", {{"publish", "tcp://127.0.0.1:1"}}},
        {"precompute", {{{"listen", "tcp://127.0.0.1:2"}, {"views", {"front.left", "front.right", "front.left"}}}}}},
       "view 'front.left' is listed twice by the precompute node on tcp://127.0.0.1:2"},
      {{{"mode", "wall"}, {"wall", wall}, {"views", nlohmann::json::object()}, {"owner", {{"publish", "tcp://127.0.0.1:1"}}},
        {"precompute", {{"listen", "tcp://127.0.0.1:2"}}}},
       "as a list of nodes"},
      {{{"mode", "wall"}, {"wall", tmp.file("none.json")}, {"views", nlohmann::json::object()},
        {"owner", {{"publish", "tcp://127.0.0.1:1"}}}},
       "cannot read it"},
      // Configs that cannot work: two nodes binding one endpoint, or headless views with nowhere to write.
      {{{"mode", "wall"}, {"wall", wall}, {"views", {{"out", "o"}}}, {"owner", {{"publish", "tcp://127.0.0.1:1"}}},
        {"precompute", {{{"listen", "tcp://127.0.0.1:2"}, {"views", {"front.left", "front.right"}}},
                        {{"listen", "tcp://localhost:2"}, {"views", {"front.left", "front.right"}}}}}},
       "'precompute' node 0's 'listen' (tcp://127.0.0.1:2) and 'precompute' node 1's 'listen' (tcp://localhost:2) "
       "bind one endpoint"},
      {{{"mode", "wall"}, {"wall", wall}, {"views", {{"out", "o"}}},
        {"owner", {{"publish", "tcp://127.0.0.1:1"}, {"barrier", "tcp://*:1"}}}},
       "the owner's 'publish' (tcp://127.0.0.1:1) and the owner's 'barrier' (tcp://*:1) bind one endpoint"},
      {{{"mode", "wall"}, {"wall", wall}, {"views", {{"out", "o"}}}, {"owner", {{"publish", "ipc://bus"}}},
        {"precompute", {{{"listen", "ipc://./bus"}, {"views", {"front.left", "front.right"}}}}}},
       "bind one endpoint"},
      {{{"mode", "wall"}, {"wall", wall}, {"views", nlohmann::json::object()}, {"owner", {{"publish", "tcp://127.0.0.1:1"}}}},
       "headless 'views' need 'out'"},
  };
  for (std::size_t i = 0; i < bad.size(); ++i) {
    const std::string path = tmp.file("bad" + std::to_string(i) + ".json");
    test::write_text(path, bad[i].first.dump());
    const auto r = launch({path, "--check"});
    EXPECT_EQ(r.exit_code, 2) << bad[i].first.dump();
    EXPECT_NE(r.err.find(bad[i].second), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  }
}

// A view that two precompute nodes list is served in row bands: its node connects to both,
// in the order the nodes are listed (the top band first).
TEST(Deploy, AViewListedByTwoNodesIsServedInRowBands) {
  test::TempDir tmp;
  test::write_text(tmp.file("w.json"), R"({"screens": [{"name": "front", "lower_left": [-1, 0, 0],
    "lower_right": [1, 0, 0], "upper_left": [-1, 1, 0]}], "head": {"position": [0, 0.5, 2]}})");
  const nlohmann::json cfg = {
      {"mode", "wall"}, {"wall", tmp.file("w.json")}, {"views", {{"out", tmp.file("out")}}},
      {"owner", {{"publish", "tcp://127.0.0.1:1"}}},
      {"precompute", {{{"listen", "tcp://127.0.0.1:2"}, {"views", {"front"}}},
                      {{"listen", "tcp://127.0.0.1:3"}, {"views", {"front"}}}}}};
  test::write_text(tmp.file("c.json"), cfg.dump());
  const auto r = launch({tmp.file("c.json"), "--bin", tmp.file("nothing-built"), "--check"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("--view front --connect tcp://127.0.0.1:2,tcp://127.0.0.1:3"), std::string::npos) << r.out;
}

// The node's pid from the launcher's "started ... (pid N)" line; 0 if not there (yet).
int started_pid(test::Background& launcher, const std::string& node) {
  for (int i = 0; i < 500; ++i) {
    const std::string err = launcher.err();
    const auto at = err.find("started " + node + " node (pid ");
    if (at != std::string::npos) return std::stoi(err.substr(err.find("(pid ", at) + 5));
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return 0;
}

// A node that fails fails the launcher, which says which and how (systemd's
// Restart=on-failure then restarts it).
TEST(Deploy, ANodeThatFailsFailsTheLauncher) {
  test::TempDir tmp;
  test::write_text(tmp.file("notes.txt"), "not a socket\n");
  for (const std::string& listen : {std::string("http://x"), "ipc://" + tmp.file("notes.txt")}) {
    nlohmann::json cfg = {{"mode", "precompute"}, {"bin", kBin}, {"precompute", {{"listen", listen}}}};
    test::write_text(tmp.file("p.json"), cfg.dump());
    const auto r = launch({tmp.file("p.json")});
    EXPECT_NE(r.exit_code, 0) << listen << ": " << r.err;
    EXPECT_NE(r.err.find("splitray-launch: precompute node failed: exit status 1"), std::string::npos) << r.err;
  }
  // Killed from outside.
  nlohmann::json cfg = {{"mode", "precompute"}, {"bin", kBin}, {"precompute", {{"listen", "ipc://" + tmp.file("l")}}}};
  test::write_text(tmp.file("k.json"), cfg.dump());
  test::Background launcher({"/usr/bin/python3", kLaunch, tmp.file("k.json")});
  const int pid = started_pid(launcher, "precompute");
  ASSERT_GT(pid, 0) << launcher.err();
  ::kill(pid, SIGKILL);
  EXPECT_EQ(launcher.wait(30.0), 1) << launcher.err();
  EXPECT_NE(launcher.err().find("precompute node failed: killed by signal 9 (SIGKILL)"), std::string::npos)
      << launcher.err();
}

// A wall's state owner that cannot bind (or dies) would leave every view waiting: the
// launcher stops them and fails.
TEST(Deploy, AWallWhoseOwnerFailsStopsTheViewsAndFails) {
  test::TempDir tmp;
  test::write_text(tmp.file("w.json"), R"({"size": [32, 24], "head": {"position": [0, 0.5, 2]}, "screens": [
    {"name": "front", "lower_left": [-1, 0, 0], "lower_right": [1, 0, 0], "upper_left": [-1, 1, 0]}]})");
  test::write_text(tmp.file("notes.txt"), "not a socket\n");
  const nlohmann::json cfg = {{"mode", "wall"},
                              {"bin", kBin},
                              {"wall", tmp.file("w.json")},
                              {"owner", {{"publish", "ipc://" + tmp.file("notes.txt")}}},
                              {"views", {{"out", tmp.file("o")}}}};
  test::write_text(tmp.file("wall.json"), cfg.dump());
  const auto r = launch({tmp.file("wall.json")});
  EXPECT_NE(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("state owner node failed: exit status 1"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("view front node stopped"), std::string::npos) << r.err;
  EXPECT_EQ(test::read_text(tmp.file("notes.txt")), "not a socket\n");

  // An owner that dies while its views wait for it.
  nlohmann::json live = cfg;
  live["owner"]["publish"] = "ipc://" + tmp.file("bus");
  test::write_text(tmp.file("live.json"), live.dump());
  test::Background launcher({"/usr/bin/python3", kLaunch, tmp.file("live.json")});
  const int owner = started_pid(launcher, "state owner");
  ASSERT_GT(owner, 0) << launcher.err();
  ASSERT_GT(started_pid(launcher, "view front"), 0) << launcher.err();
  // Once the view waits for the owner's states (its log says so: it shares the launcher's).
  for (int i = 0; i < 3000 && launcher.err().find("wall view 'front'") == std::string::npos; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_NE(launcher.err().find("wall view 'front'"), std::string::npos) << launcher.err();
  ::kill(owner, SIGKILL);
  EXPECT_EQ(launcher.wait(60.0), 1) << launcher.err();
  EXPECT_NE(launcher.err().find("state owner node failed: killed by signal 9"), std::string::npos) << launcher.err();
  EXPECT_NE(launcher.err().find("view front node stopped (0)"), std::string::npos) << launcher.err();
}

// A launcher killed outright (no chance to stop anything) still takes its nodes with it.
TEST(Deploy, ALauncherKilledTakesItsNodesWithIt) {
  test::TempDir tmp;
  nlohmann::json cfg = {{"mode", "precompute"}, {"bin", kBin}, {"precompute", {{"listen", "ipc://" + tmp.file("l")}}}};
  test::write_text(tmp.file("p.json"), cfg.dump());
  test::Background launcher({"/usr/bin/python3", kLaunch, tmp.file("p.json")});
  ASSERT_GT(started_pid(launcher, "precompute"), 0) << launcher.err();
  for (int i = 0; i < 1500 && launcher.err().find("listening on") == std::string::npos; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  launcher.signal(SIGKILL);
  EXPECT_EQ(launcher.wait(10.0), -1);
  // The node shares the launcher's log: it says it stopped, cleanly, on its own SIGTERM,
  // and then removes its socket file.
  for (int i = 0; i < 1500 && (launcher.err().find("precompute_node: stopped") == std::string::npos ||
                               std::filesystem::exists(tmp.file("l")));
       ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_NE(launcher.err().find("precompute_node: stopped"), std::string::npos) << launcher.err();
  EXPECT_FALSE(std::filesystem::exists(tmp.file("l"))) << "its socket file outlived it";
}

TEST(Deploy, BadArgumentsAndFilesAreOneLineWithoutATraceback) {
  test::TempDir tmp;
  test::write_text(tmp.file("cores.json"), R"({"mode": "embedded", "interact": {"cores": [99999]}})");
  test::write_text(tmp.file("latin1.json"), "{\"mode\": \"embedded\", \"scene\": \"caf\xe9\"}");
  test::write_text(tmp.file("deep.json"), std::string(100000, '[') + std::string(100000, ']'));
  test::write_text(tmp.file("big.json"), "{\"mode\": \"embedded\", \"scene\": \"" + std::string(2 << 20, 'x') + "\"}");
  test::write_text(tmp.file("e.json"), R"({"mode": "embedded"})");
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{tmp.file("cores.json")}, "CPU 99999"},
      {{tmp.file("e.json"), "--bin"}, "--bin needs a value"},
      {{tmp.file("latin1.json")}, "not UTF-8"},
      {{tmp.file("deep.json")}, "nested too deeply"},
      {{"/dev/zero"}, "not a regular file"},
      {{tmp.file("big.json")}, "a config is at most"},
      {{tmp.file("e.json"), "--chek"}, "unrecognized arguments: --chek; did you mean --check?"},
      {{"--check"}, "needs a config file"},
  };
  for (const auto& [args, want] : cases) {
    const auto r = launch(args);
    EXPECT_EQ(r.exit_code, 2) << want << ": " << r.err;
    EXPECT_EQ(r.err.find("Traceback"), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
    EXPECT_NE(r.err.find(want), std::string::npos) << r.err;
  }
}

}  // namespace
}  // namespace splitray
