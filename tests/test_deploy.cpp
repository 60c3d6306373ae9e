// The launcher as an operator runs it: configs in, nodes started, everything stopped.
#include <signal.h>

#include <chrono>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "test_util.h"

namespace splitray {
namespace {

const std::string kLaunch = std::string(SPLITRAY_SOURCE_DIR) + "/deploy/splitray-launch";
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
                         "--out", tmp.file("o"), "--min-frame-ms", "30"});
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

}  // namespace
}  // namespace splitray
