#include "tests/test_util.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <stdexcept>
#include <thread>
#include <variant>

#include "core/scene_builders.h"
#include "protocol/messages.h"
#include "protocol/zmq_link.h"

namespace splitray::test {

TempDir::TempDir() {
  std::random_device rd;
  path_ = std::filesystem::temp_directory_path() /
          ("splitray_test_" + std::to_string(::getpid()) + "_" + std::to_string(rd()));
  std::filesystem::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
  if (!f) throw std::runtime_error("cannot write " + path);
}

std::string data_uri(std::span<const unsigned char> in) {
  static const char* tbl = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out = "data:application/octet-stream;base64,";
  for (std::size_t i = 0; i < in.size(); i += 3) {
    const unsigned v = (in[i] << 16) | ((i + 1 < in.size() ? in[i + 1] : 0) << 8) | (i + 2 < in.size() ? in[i + 2] : 0);
    out += {tbl[(v >> 18) & 63], tbl[(v >> 12) & 63], i + 1 < in.size() ? tbl[(v >> 6) & 63] : '=',
            i + 2 < in.size() ? tbl[v & 63] : '='};
  }
  return out;
}

std::vector<unsigned char> make_glb(const std::string& json_text, const std::vector<unsigned char>& bin) {
  std::string j = json_text;
  while (j.size() % 4) j += ' ';
  std::vector<unsigned char> b = bin;
  while (b.size() % 4) b.push_back(0);
  std::vector<unsigned char> out;
  auto u32 = [&](std::uint32_t v) {
    for (int i = 0; i < 4; ++i) out.push_back(static_cast<unsigned char>(v >> (8 * i)));
  };
  for (char c : std::string("glTF")) out.push_back(static_cast<unsigned char>(c));
  u32(2);
  u32(static_cast<std::uint32_t>(12 + 8 + j.size() + 8 + b.size()));
  u32(static_cast<std::uint32_t>(j.size()));
  u32(0x4E4F534A);
  out.insert(out.end(), j.begin(), j.end());
  u32(static_cast<std::uint32_t>(b.size()));
  u32(0x004E4942);
  out.insert(out.end(), b.begin(), b.end());
  return out;
}

std::string read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

ProcessResult run_process(const std::vector<std::string>& argv, const std::vector<std::string>& unset_env,
                          double timeout_s, const std::string& cwd) {
  Background child(argv, unset_env, cwd);
  ProcessResult r;
  r.exit_code = child.wait(timeout_s);
  if (r.exit_code == -2) throw std::runtime_error(argv[0] + " did not finish within its time limit");
  r.out = child.out();
  r.err = child.err();
  return r;
}

Background::Background(const std::vector<std::string>& argv, const std::vector<std::string>& unset_env,
                       const std::string& cwd) {
  const std::string out_path = dir_.file("stdout"), err_path = dir_.file("stderr");
  const pid_t parent = ::getpid();
  pid_ = ::fork();
  if (pid_ < 0) throw std::runtime_error("fork failed");
  if (pid_ == 0) {
    // If the test process dies without its destructors (a ctest timeout kills it), the
    // child is told to stop too (SIGTERM: a launcher then stops what it started).
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) ::_exit(127);
    if (!cwd.empty() && ::chdir(cwd.c_str()) != 0) ::_exit(127);
    for (const auto& name : unset_env) ::unsetenv(name.c_str());
    int in = ::open("/dev/null", O_RDONLY);
    int out = ::open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    int err = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(in, 0);
    ::dup2(out, 1);
    ::dup2(err, 2);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    ::execv(args[0], args.data());
    ::_exit(127);
  }
}

Background::~Background() {
  if (!reaped_ && pid_ > 0) {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, &status_, 0);
  }
}

bool Background::running() {
  if (reaped_) return false;
  const pid_t r = ::waitpid(pid_, &status_, WNOHANG);
  if (r == pid_) reaped_ = true;
  return !reaped_;
}

void Background::signal(int sig) {
  if (!reaped_) ::kill(pid_, sig);
}

int Background::wait(double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (running()) {
    if (std::chrono::steady_clock::now() > deadline) return -2;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return WIFEXITED(status_) ? WEXITSTATUS(status_) : -1;
}

std::string Background::out() const { return read_text(dir_.file("stdout")); }
std::string Background::err() const { return read_text(dir_.file("stderr")); }

int free_port() {
  for (;;) {
    int s = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = 0;
    if (::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) {
      socklen_t len = sizeof a;
      ::getsockname(s, reinterpret_cast<sockaddr*>(&a), &len);
      ::close(s);
      return ntohs(a.sin_port);
    }
    ::close(s);
  }
}

namespace {

long status_kib(int pid, const std::string& field) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(f, line);)
    if (line.rfind(field, 0) == 0) return std::stol(line.substr(field.size()));
  return -1;
}

}  // namespace

long rss_kib(int pid) { return status_kib(pid, "VmRSS:"); }

long peak_rss_kib(int pid) { return status_kib(pid, "VmHWM:"); }

std::string xvfb_run() {
  const std::string path = SPLITRAY_XVFB_RUN;
  return !path.empty() && std::filesystem::exists(path) ? path : "";
}

bool one_line(const std::string& s) {
  return !s.empty() && s.find('\n') == s.size() - 1;
}

ProcessResult run_interact(std::vector<std::string> args, const std::vector<std::string>& unset_env) {
  args.insert(args.begin(), kInteract);
  return run_process(args, unset_env);
}

std::vector<std::string> precompute_args(const std::string& endpoint, const std::string& shm) {
  std::vector<std::string> a = {kPrecompute, "--scene", "demo", "--listen", endpoint, "--threads", "1"};
  if (!shm.empty()) a.insert(a.end(), {"--shm", shm});
  return a;
}

std::string frame_file(const std::string& dir, int i) {
  char name[32];
  std::snprintf(name, sizeof name, "/frame_%04d.exr", i);
  return dir + name;
}

nlohmann::json stats_of(const std::string& dir) {
  return nlohmann::json::parse(read_text(dir + "/stats.json"));
}

protocol::Limits demo_limits() {
  return protocol::limits_for(demo_scene());
}

bool handshake(protocol::DealerLink& link) {
  const auto hello = protocol::encode(protocol::Hello{protocol::kVersion, protocol::Role::Interact,
                                                      protocol::scene_hash(demo_scene()), "test"});
  for (int attempt = 0; attempt < 1000; ++attempt) {
    link.send(hello);
    for (auto r = link.receive(std::chrono::milliseconds(20)); r;
         r = link.receive(std::chrono::milliseconds(0)))
      if (std::holds_alternative<protocol::Hello>(protocol::decode(r->bytes, demo_limits()))) return true;
  }
  return false;
}

std::string sanitizer_report(const std::string& log) {
  for (const char* mark : {"ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "WARNING: ThreadSanitizer",
                           "ERROR: ThreadSanitizer", "runtime error:"}) {
    const auto at = log.find(mark);
    if (at == std::string::npos) continue;
    std::size_t begin = log.rfind('\n', at);
    begin = begin == std::string::npos ? 0 : begin + 1;
    return log.substr(begin, log.find('\n', at) - begin);  // npos - begin: to the end
  }
  return {};
}

}  // namespace splitray::test
