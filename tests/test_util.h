// Helpers shared by the tests: temporary folders and running a real child process.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace splitray::test {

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

struct ProcessResult {
  int exit_code = -1;  // -1 if killed by a signal
  std::string out, err;
};

// Runs `argv` (argv[0] is a path) with an environment of the parent's minus `unset_env`,
// stdin closed, waiting at most `timeout_s` seconds (then kills it and fails).
ProcessResult run_process(const std::vector<std::string>& argv, const std::vector<std::string>& unset_env = {},
                          double timeout_s = 120.0);

}  // namespace splitray::test
