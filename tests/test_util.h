// Helpers shared by the tests: temporary folders and running a real child process.
#pragma once

#include <filesystem>
#include <nlohmann/json_fwd.hpp>
#include <span>
#include <string>
#include <vector>

namespace splitray::protocol {
class DealerLink;
struct Limits;
}  // namespace splitray::protocol

namespace splitray::test {

// The binaries under test and what ships beside them (paths from the build).
inline constexpr const char* kInteract = SPLITRAY_INTERACT_NODE;
inline constexpr const char* kPrecompute = SPLITRAY_PRECOMPUTE_NODE;
inline constexpr const char* kProxy = SPLITRAY_DELAY_PROXY;
inline const std::string kLaunch = std::string(SPLITRAY_SOURCE_DIR) + "/deploy/splitray-launch";
inline const std::string kCave3Wall = std::string(SPLITRAY_SOURCE_DIR) + "/deploy/configs/cave3.wall.json";

// The split frames' tolerance against the full trace (the exactness tests, test_split.cpp).
inline constexpr float kTolerance = 1e-4f;

// A fresh folder under the system's temp directory, removed when this goes out of scope.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

void write_text(const std::string& path, const std::string& text);
std::string read_text(const std::string& path);
// The bytes as a glTF buffer's data URI (base64).
std::string data_uri(std::span<const unsigned char> bytes);
// A GLB file of a JSON chunk and a BIN chunk, each padded to 4 bytes.
std::vector<unsigned char> make_glb(const std::string& json_text, const std::vector<unsigned char>& bin);

struct ProcessResult {
  int exit_code = -1;  // -1 if killed by a signal
  std::string out, err;
};

// Runs `argv` as Background does and waits at most `timeout_s` seconds for it (then kills
// it and throws).
ProcessResult run_process(const std::vector<std::string>& argv, const std::vector<std::string>& unset_env = {},
                          double timeout_s = 120.0, const std::string& cwd = {});

// A child process running in the background, its output going to files; killed (and
// reaped) when this goes out of scope, whatever happened.
class Background {
 public:
  // argv[0] is a path; the environment is the parent's minus `unset_env`; stdin closed;
  // it runs in `cwd` (default: the parent's).
  explicit Background(const std::vector<std::string>& argv, const std::vector<std::string>& unset_env = {},
                      const std::string& cwd = {});
  ~Background();
  Background(const Background&) = delete;
  Background& operator=(const Background&) = delete;

  int pid() const { return pid_; }
  bool running();
  void signal(int sig);
  // Waits at most timeout_s for it to exit; returns its exit code (-1: killed by a
  // signal; -2: still running after the timeout).
  int wait(double timeout_s);
  std::string out() const;
  std::string err() const;

 private:
  TempDir dir_;
  int pid_ = -1;
  int status_ = 0;
  bool reaped_ = false;
};

// A TCP port on loopback that nothing listens on right now.
int free_port();

// The resident set of process `pid` in KiB (VmRSS in /proc/PID/status); -1 if it is gone.
long rss_kib(int pid);
// The peak resident set of process `pid` so far in KiB (VmHWM); -1 if it is gone.
long peak_rss_kib(int pid);

// xvfb-run's path, or empty where there is none (the window tests then skip).
std::string xvfb_run();

// Whether a node's output is one line, ending in a newline.
bool one_line(const std::string& s);

// interact_node with `args`, run as run_process runs it.
ProcessResult run_interact(std::vector<std::string> args, const std::vector<std::string>& unset_env = {});

// A precompute node on the demo scene, one thread, listening on `endpoint` (and writing
// frames to the shared-memory ring `shm` too, if given).
std::vector<std::string> precompute_args(const std::string& endpoint, const std::string& shm = {});

// Where a scripted interact node writing to `dir` puts frame `i`, and its stats.json read.
std::string frame_file(const std::string& dir, int i);
nlohmann::json stats_of(const std::string& dir);

// The message limits for the demo scene.
protocol::Limits demo_limits();
// Says hello (the demo scene's, as an interact node) until the precompute node answers;
// false if it never does.
bool handshake(protocol::DealerLink& link);

// The first line of a sanitizer's report in a process's log (AddressSanitizer, LeakSanitizer,
// ThreadSanitizer, UndefinedBehaviorSanitizer), or empty if there is none.
std::string sanitizer_report(const std::string& log);

}  // namespace splitray::test
