// A chaos soak of both nodes: random scripted sessions while the test kills and restarts
// either node, cuts the link and throws malformed messages at both. It asserts that no
// process crashes (exit statuses, no sanitizer report), that nothing hangs (every frame
// within a deadline, link cut or not), that memory stops growing, that shared memory and
// ipc sockets are cleaned up, and that every exact frame equals the full trace.
//
// Bounded: SPLITRAY_SOAK_SECONDS (default 120) is its length, SPLITRAY_SOAK_SEED (default
// 1) the seed of its scripts and of what it does when. Both are printed first, so that a
// failure can be replayed: the seed fixes the scripts and the order and spacing of the
// events; the processes' timing is the host's. A soak longer than ctest's 300 s runs the
// binary itself: SPLITRAY_SOAK_SECONDS=1800 splitray_tests --gtest_filter='Chaos.*'.
#include <signal.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/image.h"
#include "protocol/messages.h"
#include "core/scene_builders.h"
#include "protocol/shm_ring.h"
#include "tests/test_util.h"
#include "protocol/zmq_link.h"

namespace splitray {
namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;
using namespace std::chrono_literals;

using test::frame_file;
using test::kInteract;
using test::kPrecompute;
using test::kProxy;
using test::kTolerance;
using test::precompute_args;
constexpr const char* kChaosSize = "96x64";
constexpr int kFrameMs = 50;          // --min-frame-ms: an interactive pace
constexpr double kFrameDeadline = 5;  // s: the most any frame may take, whatever the peer does
// Memory: over the second half of the soak, a long-lived node's resident set may grow by at
// most this much (a leak of one 96x64 G-buffer a frame, 250 KB, would be hundreds of MiB),
// the interact node's by 2 KiB more per frame: it holds stats.json (about 1.5 KiB a frame)
// until the end.
constexpr long kRssGrowthKib = 8 * 1024;
constexpr long kStatsKibPerFrame = 2;

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double env_number(const char* name, double fallback) {
  const char* v = std::getenv(name);
  return v && *v ? std::strtod(v, nullptr) : fallback;
}

// --- Random sessions ---

// Segments of one change (a selection, a camera move, a move of an object) and quiet
// frames after it, so that the precompute node's frames have time to arrive. Moves stay
// within a small range of the start, so the scene stays recognisable.
json random_script(std::mt19937_64& rng, int frames) {
  const std::vector<std::vector<std::string>> selections = {
      {"door"}, {"window"}, {"glass_ball"}, {"door", "window"}, {"car"}, {"mirror"}, {}};
  const std::vector<std::string> movable = {"door", "window", "glass_ball", "mirror"};
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::map<std::string, glm::vec3> offset;
  float door_deg = 0.0f;
  json out = json::array();
  while (static_cast<int>(out.size()) < frames) {
    json f = json::object();
    switch (rng() % 4) {
      case 0:
        f["select"] = selections[rng() % selections.size()];
        break;
      case 1: {
        // About the demo's own camera: 0.56 rad around the car, 9 units out.
        const float a = 0.56f + (u(rng) - 0.5f) * 1.2f, r = 8.0f + 1.5f * u(rng), h = 2.2f + 1.6f * u(rng);
        f["camera"] = {{"eye", {r * std::sin(a), h, r * std::cos(a)}}};
        break;
      }
      case 2: {
        const std::string& name = movable[rng() % movable.size()];
        glm::vec3& o = offset[name];
        glm::vec3 by{(u(rng) - 0.5f) * 0.3f, 0.0f, (u(rng) - 0.5f) * 0.3f};
        for (int k : {0, 2})
          if (std::abs(o[k] + by[k]) > 0.5f) by[k] = -by[k];
        o += by;
        f["translate"] = {{"object", name}, {"by", {by.x, by.y, by.z}}};
        break;
      }
      default: {
        float deg = (u(rng) - 0.5f) * 30.0f;
        if (door_deg + deg > 0.0f || door_deg + deg < -70.0f) deg = -deg;
        door_deg += deg;
        f["rotate"] = {{"object", "door"}, {"axis", {0, 1, 0}}, {"deg", deg}, {"pivot", {0.7, 0.4, 0.9}}};
        break;
      }
    }
    out.push_back(f);
    for (int quiet = 2 + static_cast<int>(rng() % 12); quiet > 0; --quiet) out.push_back(json::object());
  }
  out.erase(out.begin() + frames, out.end());
  return json{{"frames", out}};
}

// --- Malformed messages ---

// A message its receiver must drop: random bytes, a hello cut short, a hello of another
// version or scene, random tables behind the protocol's identifier, a valid message with
// bytes flipped. Never a flipped hello: that could pass for a real peer's and then speak
// for it. `role` is the sender's.
std::vector<std::uint8_t> malformed(std::mt19937_64& rng, protocol::Role role, std::uint64_t hash) {
  auto random_bytes = [&](std::size_t n) {
    std::vector<std::uint8_t> b(n);
    for (auto& x : b) x = static_cast<std::uint8_t>(rng());
    return b;
  };
  const auto hello = protocol::encode(protocol::Hello{protocol::kVersion, role, hash, "chaos"});
  switch (rng() % 6) {
    case 0:
      return random_bytes(rng() % 200);
    case 1:
      return {hello.begin(), hello.begin() + static_cast<long>(rng() % (hello.size() - 1))};
    case 2:
      return protocol::encode(protocol::Hello{protocol::kVersion + 1 + static_cast<std::uint32_t>(rng() % 5), role,
                                              hash, "chaos"});
    case 3:
      return protocol::encode(protocol::Hello{protocol::kVersion, role, hash ^ (rng() | 1), "chaos"});
    case 4: {
      auto b = random_bytes(8 + rng() % 300);
      std::copy_n("SRAY", 4, b.begin() + 4);
      return b;
    }
    default: {
      auto b = rng() % 2 ? protocol::encode(protocol::Heartbeat{rng(), rng()})
                         : protocol::encode(protocol::Stats{rng(), rng() % 100, 0, 0, 0, 0, 0, 0, 0, 1.0f});
      for (int flips = 1 + static_cast<int>(rng() % 4); flips > 0; --flips) b[8 + rng() % (b.size() - 8)] ^= 1 + rng() % 255;
      return b;
    }
  }
}

// Connects a raw DEALER to `endpoint` and sends it `n` malformed messages; returns how many
// went out (until the connection is up, sends are dropped).
int throw_garbage(const std::string& endpoint, int n, std::mt19937_64& rng, std::uint64_t hash) {
  protocol::DealerLink raw(endpoint);
  int sent = 0;
  for (const auto until = Clock::now() + 2s; sent < n && Clock::now() < until;) {
    if (raw.send(malformed(rng, protocol::Role::Interact, hash)))
      ++sent;
    else
      std::this_thread::sleep_for(5ms);
  }
  std::this_thread::sleep_for(200ms);  // let them leave before the socket closes
  return sent;
}

// --- Processes ---

// A process's end: the status expected and no sanitizer report in its log.
void expect_exit(test::Background& p, int want, const std::string& what) {
  EXPECT_EQ(p.wait(10.0), want) << what << ": " << p.err();
  const std::string report = test::sanitizer_report(p.err());
  EXPECT_TRUE(report.empty()) << what << ": " << report;
}

// One scripted interact node, and the watch on its frames.
struct InteractRun {
  std::string name, script, out;
  int frames = 0;
  std::unique_ptr<test::Background> proc;
  int written = 0;  // frames seen on disk, in order
  Clock::time_point last_frame;
  double max_gap_s = 0.0;
  bool ended = false;  // exited, and checked

  InteractRun(std::string n, const test::TempDir& tmp, const json& s, const std::string& endpoint,
              const std::string& shm)
      : name(std::move(n)), script(tmp.file(name + ".json")), out(tmp.file(name)),
        frames(static_cast<int>(s["frames"].size())) {
    test::write_text(script, s.dump());
    std::vector<std::string> a = {kInteract,   "--headless", "--size",         kChaosSize,
                                  "--script",  script,       "--out",          out,
                                  "--connect", endpoint,     "--min-frame-ms", std::to_string(kFrameMs),
                                  "--threads", "1",          "--max-spp",      "1"};
    if (!shm.empty()) a.insert(a.end(), {"--shm", shm});
    proc = std::make_unique<test::Background>(a);
    last_frame = Clock::now();
  }

  // Notes the frames written since the last look; false if the next one is overdue (the
  // node hangs, or waits for its peer).
  bool on_time() {
    if (ended) return true;
    while (written < frames && std::filesystem::exists(frame_file(out, written))) {
      max_gap_s = std::max(max_gap_s, seconds_since(last_frame));
      last_frame = Clock::now();
      ++written;
    }
    return seconds_since(last_frame) <= kFrameDeadline;
  }

  // After a clean exit: every frame written and stats.json complete.
  void expect_complete() {
    on_time();
    ended = true;
    EXPECT_EQ(written, frames) << name;
    const json stats = json::parse(test::read_text(out + "/stats.json"), nullptr, false);
    ASSERT_TRUE(stats.is_object() && stats.contains("frames")) << name << ": no complete stats.json";
    EXPECT_EQ(static_cast<int>(stats["frames"].size()), frames) << name;
  }
};

// A session whose run completed: its script and output, for the comparison at the end.
struct Finished {
  std::string name, script, out;
};

struct MemorySample {
  double t;
  long precompute_kib, interact_kib;
  int frames;  // written by the interact node so far
};

// The growth over the second half: the largest sample of the last quarter against the
// largest of the second quarter (the first quarter warms up).
long second_half_growth(const std::vector<MemorySample>& s, long MemorySample::*field) {
  if (s.size() < 8) return 0;
  long mid = 0, end = 0;
  for (std::size_t i = s.size() / 4; i < s.size() / 2; ++i) mid = std::max(mid, s[i].*field);
  for (std::size_t i = 3 * s.size() / 4; i < s.size(); ++i) end = std::max(end, s[i].*field);
  return end - mid;
}

// --- The soak ---

// Two sessions side by side. A: a precompute node and one interact node for the whole soak,
// over tcp through the delay proxy, whose link is stalled and reset; they are the
// long-lived nodes whose memory is sampled. B: a precompute node over ipc and shared memory
// that is killed, stopped and restarted, replaced for a while by a peer that answers with
// garbage, and interact nodes that run one random session after another, some killed
// midway. Both precompute nodes also get malformed messages from raw DEALERs.
class Soak {
 public:
  Soak(double seconds, std::uint64_t seed)
      : seconds_(seconds), rng_(seed), scripts_rng_(seed ^ 0x5c7191), noise_rng_(seed ^ 0xfa4e), hash_(protocol::scene_hash(demo_scene())),
        shm_("/splitray-chaos-" + std::to_string(::getpid())), ipc_path_(tmp_.file("b.sock")),
        endpoint_b_("ipc://" + ipc_path_) {}
  Soak(const Soak&) = delete;
  Soak& operator=(const Soak&) = delete;
  // Whatever happened, every process stopped, and what a killed one left removed.
  ~Soak() {
    run_b_.reset();
    long_run_.reset();
    pre_b_.reset();
    ::shm_unlink(shm_.c_str());
  }

  void run() {
    const int port_a = test::free_port(), proxy_port = test::free_port();
    endpoint_a_ = "tcp://127.0.0.1:" + std::to_string(port_a);
    pre_a_ = std::make_unique<test::Background>(precompute_args(endpoint_a_));
    proxy_ = std::make_unique<test::Background>(
        std::vector<std::string>{kProxy, "--listen", std::to_string(proxy_port), "--to", std::to_string(port_a),
                                 "--delay-ms", "5", "--max-seconds", std::to_string(static_cast<int>(seconds_ * 3 + 300))});
    start_pre_b();
    std::this_thread::sleep_for(300ms);  // the proxy's signal handlers are set before the first cut
    long_run_ = std::make_unique<InteractRun>("a", tmp_, random_script(scripts_rng_, static_cast<int>(seconds_ * 1000 / kFrameMs)),
                                              "tcp://127.0.0.1:" + std::to_string(proxy_port), "");
    start_run_b();
    const auto start = Clock::now();
    auto next_event = start + 1s, next_sample = start;
    // The long-lived session paces the soak; frames may take longer than kFrameMs on a
    // loaded machine, so its end has a bound of its own.
    const double limit_s = seconds_ * 2 + 60;
    while (long_run_->proc->running()) {
      if (seconds_since(start) > limit_s) {
        ADD_FAILURE() << "the soak did not end within " << limit_s << " s";
        return;
      }
      if (!tick()) return;
      if (Clock::now() >= next_sample) {
        next_sample += 250ms;
        memory_.push_back({seconds_since(start), test::rss_kib(pre_a_->pid()), test::rss_kib(long_run_->proc->pid()),
                           long_run_->written});
      }
      if (Clock::now() >= next_event) {
        event();
        next_event = Clock::now() + std::chrono::milliseconds(400 + rng_() % 1600);
      }
      std::this_thread::sleep_for(20ms);
    }
    soak_s_ = seconds_since(start);
    expect_exit(*long_run_->proc, 0, "interact node a");
    long_run_->expect_complete();
    EXPECT_LE(long_run_->max_gap_s, kFrameDeadline);
    finished_.push_back({long_run_->name, long_run_->script, long_run_->out});
    finish();
  }

  // Renders every finished session fully and compares its exact frames.
  void compare_frames() {
    for (const Finished& f : finished_) {
      const std::string full = f.out + "_full";
      const auto r = test::run_process({kInteract, "--headless", "--size", kChaosSize, "--script", f.script,
                                        "--out", full, "--mode", "full", "--threads", "2", "--max-spp", "1"},
                                       {}, 600.0);
      ASSERT_EQ(r.exit_code, 0) << r.err;
      const json stats = json::parse(test::read_text(f.out + "/stats.json"))["frames"];
      for (std::size_t i = 0; i < stats.size(); ++i) {
        const std::string mode = stats[i]["mode"];
        if (mode == "warped") continue;  // approximate by design
        const float d = max_abs_diff(read_exr(frame_file(f.out, static_cast<int>(i))),
                                     read_exr(frame_file(full, static_cast<int>(i))));
        ++(mode == "split" ? split_checked_ : full_checked_);
        if (d > kTolerance && wrong_frames_++ < 5)  // the first few in full, then a count
          ADD_FAILURE() << "session " << f.name << ", frame " << i << " differs by " << d << ": " << stats[i].dump();
      }
      std::filesystem::remove_all(full);
    }
    EXPECT_EQ(wrong_frames_, 0) << "exact frames that differ from the full trace";
  }

  void report() const {
    const long pre_growth = second_half_growth(memory_, &MemorySample::precompute_kib);
    const long inter_growth = second_half_growth(memory_, &MemorySample::interact_kib);
    std::printf(
        "[chaos] %.0f s: precompute node b killed %d, stopped %d (ring and socket reclaimed after %d kills), "
        "interact node b restarted %d, sessions %zu finished; link a stalled %d, reset %d; malformed messages: "
        "%d to precompute a, %d to precompute b, %d to interact nodes from %d garbage peers; frames checked: "
        "%d split, %d full\n",
        soak_s_, kills_, stops_, reclaims_, interact_restarts_, finished_.size(), stalls_, resets_, garbage_a_,
        garbage_b_, garbage_interact_, fake_peers_, split_checked_, full_checked_);
    if (!memory_.empty())
      std::printf("[chaos] VmRSS precompute a %ld -> %ld KiB (second half +%ld), interact a %ld -> %ld KiB "
                  "(second half +%ld); bounds +%ld and +%ld KiB\n",
                  memory_[memory_.size() / 4].precompute_kib, memory_.back().precompute_kib, pre_growth,
                  memory_[memory_.size() / 4].interact_kib, memory_.back().interact_kib, inter_growth, kRssGrowthKib,
                  interact_bound_kib());
  }

  long interact_bound_kib() const {
    if (memory_.empty()) return kRssGrowthKib;
    return kRssGrowthKib + kStatsKibPerFrame * (memory_.back().frames - memory_[memory_.size() / 4].frames);
  }

  void expect_memory_flat() const {
    ASSERT_GE(memory_.size(), 8u);
    EXPECT_LE(second_half_growth(memory_, &MemorySample::precompute_kib), kRssGrowthKib) << "precompute node a";
    EXPECT_LE(second_half_growth(memory_, &MemorySample::interact_kib), interact_bound_kib()) << "interact node a";
  }

  void expect_sessions_used_the_precompute_nodes() const {
    // Not a vacuous soak: both sessions' frames came from their precompute nodes, often.
    const json a = json::parse(test::read_text(long_run_->out + "/stats.json"));
    int tcp = 0;
    for (const auto& f : a["frames"]) tcp += f["mode"] == "split" && f["source"] == "tcp";
    EXPECT_GT(tcp, long_run_->frames / 10) << "session a";
    EXPECT_GT(shm_frames_, 0) << "the b sessions never used the ring";
  }

 private:
  enum class PreB { Up, Down, Fake };

  // One look at everything; false if the soak must stop (a crash or a hang).
  bool tick() {
    const auto now = Clock::now();
    for (InteractRun* r : {long_run_.get(), run_b_.get()})
      if (r && !r->on_time()) {
        ADD_FAILURE() << "interact node " << r->name << " hangs: "
                      << (r->written < r->frames ? "frame " + std::to_string(r->written) + " not written"
                                                 : std::string("all frames written, but no exit"))
                      << " within " << kFrameDeadline << " s: " << r->proc->err();
        return false;
      }
    if (run_b_ && !run_b_->proc->running()) {
      end_run_b();
      if (!finishing_) start_run_b();
    }
    if (!pre_a_->running()) {
      ADD_FAILURE() << "precompute node a died: " << pre_a_->err();
      return false;
    }
    if (pre_b_state_ == PreB::Up && !pre_b_->running()) {
      ADD_FAILURE() << "precompute node b died: " << pre_b_->err();
      return false;
    }
    if (stalled_ && now >= restore_at_) {
      proxy_->signal(SIGUSR2);
      stalled_ = false;
    }
    if (fake_) serve_fake();
    if (pre_b_state_ != PreB::Up && now >= pre_b_back_at_) {
      fake_.reset();
      start_pre_b();
    }
    if (reclaim_) check_reclaim();
    return true;
  }

  // Every event draws the same two numbers, done or not, so that a seed replays the same
  // sequence of events whatever the timing made of the ones before.
  void event() {
    const bool b_steady = pre_b_state_ == PreB::Up && !reclaim_;
    const std::uint64_t kind = rng_();
    event_rng_.seed(rng_());
    switch (kind % 8) {
      case 0:
        if (b_steady) kill_pre_b(PreB::Down);
        break;
      case 1:
        if (b_steady) stop_pre_b();
        break;
      case 2:
        if (b_steady) kill_pre_b(PreB::Fake);
        break;
      case 3:
        if (run_b_) restart_run_b();
        break;
      case 4:
      case 5:
        if (stalled_) break;
        if (event_rng_() % 3 == 0) {
          proxy_->signal(SIGHUP);
          ++resets_;
        } else {
          proxy_->signal(SIGUSR1);
          stalled_ = true;
          restore_at_ = Clock::now() + outage();
          ++stalls_;
        }
        break;
      case 6:
        garbage_a_ += throw_garbage(endpoint_a_, 4 + static_cast<int>(event_rng_() % 12), event_rng_, hash_);
        break;
      default:
        if (pre_b_state_ == PreB::Up) garbage_b_ += throw_garbage(endpoint_b_, 4 + static_cast<int>(event_rng_() % 12), event_rng_, hash_);
        break;
    }
  }

  // Mostly short; a third longer than a frame's deadline, so that a node that waited for its
  // peer would miss it.
  std::chrono::milliseconds outage() {
    return std::chrono::milliseconds(event_rng_() % 3 == 0 ? 5500 + event_rng_() % 2500 : 300 + event_rng_() % 1700);
  }

  void start_pre_b() {
    pre_b_ = std::make_unique<test::Background>(precompute_args(endpoint_b_, shm_));
    pre_b_state_ = PreB::Up;
    if (killed_b_) reclaim_ = Reclaim{pre_b_->pid(), Clock::now() + 30s};
    killed_b_ = false;
  }

  // SIGKILL: the segment and the socket file stay behind, for the restarted node to reclaim.
  void kill_pre_b(PreB then) {
    pre_b_->signal(SIGKILL);
    expect_exit(*pre_b_, -1, "precompute node b, killed");
    ++kills_;
    killed_b_ = true;
    pre_b_state_ = then;
    pre_b_back_at_ = Clock::now() + (then == PreB::Fake ? std::chrono::milliseconds(1500 + event_rng_() % 2500) : outage());
    if (then == PreB::Fake) {
      fake_ = std::make_unique<protocol::RouterLink>(endpoint_b_);
      fake_hello_ = event_rng_() % 2 == 0;
      ++fake_peers_;
    }
  }

  // SIGTERM: a clean exit, which removes the ring and the socket file.
  void stop_pre_b() {
    pre_b_->signal(SIGTERM);
    expect_exit(*pre_b_, 0, "precompute node b, stopped");
    ++stops_;
    expect_cleaned_up("after a clean stop");
    pre_b_state_ = PreB::Down;
    pre_b_back_at_ = Clock::now() + outage();
  }

  void expect_cleaned_up(const std::string& when) {
    EXPECT_FALSE(std::filesystem::exists("/dev/shm" + shm_)) << "shared memory " << shm_ << " left " << when;
    if (std::filesystem::exists(ipc_path_)) ++sockets_left_;
  }

  // A garbage peer where precompute node b was: every message answered with malformed ones
  // (and, in half of them, a real hello first, so that the interact node sends its state).
  void serve_fake() {
    for (int i = 0; i < 16; ++i) {
      auto m = fake_->receive(0ms);
      if (!m) return;
      if (fake_hello_ && noise_rng_() % 4 == 0)
        fake_->send(m->peer, protocol::encode(protocol::Hello{protocol::kVersion, protocol::Role::Precompute, hash_, "fake"}));
      for (int k = 1 + static_cast<int>(noise_rng_() % 2); k > 0; --k)
        garbage_interact_ += fake_->send(m->peer, malformed(noise_rng_, protocol::Role::Precompute, hash_));
    }
  }

  // After a restart that followed a kill: the new node owns the ring of that name (it
  // replaced the dead one's) and listens on the socket file again.
  void check_reclaim() {
    std::optional<protocol::ShmRing> ring;
    try {
      ring = protocol::ShmRing::open(shm_);
    } catch (const Error&) {
    }
    if (ring && ring->writer_pid() == reclaim_->pid && std::filesystem::exists(ipc_path_)) {
      ++reclaims_;
      reclaim_.reset();
    } else if (Clock::now() > reclaim_->deadline) {
      ADD_FAILURE() << "the restarted precompute node b did not reclaim " << shm_ << " within 30 s";
      reclaim_.reset();
    }
  }

  void start_run_b() {
    const std::string name = "b" + std::to_string(++runs_b_);
    run_b_ = std::make_unique<InteractRun>(name, tmp_, random_script(scripts_rng_, 40 + static_cast<int>(scripts_rng_() % 80)),
                                           endpoint_b_, shm_);
  }

  // A run that ended on its own: it exited 0 with all it was asked for.
  void end_run_b() {
    expect_exit(*run_b_->proc, 0, "interact node " + run_b_->name);
    run_b_->expect_complete();
    const json stats = json::parse(test::read_text(run_b_->out + "/stats.json"), nullptr, false);
    if (stats.is_object())
      for (const auto& f : stats["frames"]) shm_frames_ += f["mode"] == "split" && f["source"] == "shm";
    const std::string log = run_b_->proc->err();
    if (log.find("dropped a message") != std::string::npos || log.find("refusing") != std::string::npos)
      ++interact_saw_garbage_;
    finished_.push_back({run_b_->name, run_b_->script, run_b_->out});
    run_b_.reset();
  }

  // Midway, by SIGKILL, or by SIGTERM, on which it stops at a frame boundary with what it
  // did written whole (stats.json says "stopped"); a new session starts at once.
  void restart_run_b() {
    const int sig = event_rng_() % 2 ? SIGKILL : SIGTERM;
    run_b_->proc->signal(sig);
    const int status = run_b_->proc->wait(10.0);
    const json stats =
        status == 0 ? json::parse(test::read_text(run_b_->out + "/stats.json"), nullptr, false) : json();
    const bool stopped = stats.is_object() && stats.contains("stopped");
    if (status == 0 && !stopped) {  // it had just finished
      end_run_b();
    } else {
      if (stopped) {
        run_b_->on_time();
        EXPECT_EQ(sig, SIGTERM) << run_b_->name;
        EXPECT_EQ(stats["stopped"]["by"], "SIGTERM") << run_b_->name;
        EXPECT_EQ(static_cast<int>(stats["frames"].size()), run_b_->written) << run_b_->name << ": stats.json";
      } else {
        EXPECT_EQ(status, -1) << run_b_->name << ": " << run_b_->proc->err();
      }
      EXPECT_TRUE(test::sanitizer_report(run_b_->proc->err()).empty()) << run_b_->proc->err();
      ++interact_restarts_;
      std::filesystem::remove_all(run_b_->out);
      run_b_.reset();
    }
    start_run_b();
  }

  // The soak is over: the link restored, precompute node b back, its last session finished,
  // then every node stopped cleanly, with nothing left behind.
  void finish() {
    finishing_ = true;
    if (stalled_) proxy_->signal(SIGUSR2);
    stalled_ = false;
    if (pre_b_state_ != PreB::Up) {
      fake_.reset();
      start_pre_b();
    }
    // A ring is made at the first frame: a restarted node reclaims the dead one's only once
    // a session gives it work.
    while (run_b_ || reclaim_) {
      if (!tick()) return;
      if (reclaim_ && !run_b_) start_run_b();
      std::this_thread::sleep_for(20ms);
    }
    pre_b_->signal(SIGTERM);
    expect_exit(*pre_b_, 0, "precompute node b, at the end");
    expect_cleaned_up("at the end");
    EXPECT_EQ(sockets_left_, 0) << "the ipc socket file " << ipc_path_ << " outlived its precompute node after "
                                << sockets_left_ << " clean exits of " << stops_ + 1;
    pre_a_->signal(SIGTERM);
    expect_exit(*pre_a_, 0, "precompute node a");
    EXPECT_NE(pre_a_->err().find("dropped a message"), std::string::npos) << pre_a_->err();
    EXPECT_GT(interact_saw_garbage_ + (garbage_interact_ == 0), 0) << "no interact node logged a dropped message";
  }

  test::TempDir tmp_;
  double seconds_, soak_s_ = 0.0;
  // Events; one event's own choices; the scripts; what the garbage peer answers (timing's).
  std::mt19937_64 rng_, event_rng_, scripts_rng_, noise_rng_;
  std::uint64_t hash_;
  std::string shm_, ipc_path_, endpoint_b_, endpoint_a_;
  std::unique_ptr<test::Background> pre_a_, proxy_, pre_b_;
  std::unique_ptr<InteractRun> long_run_, run_b_;
  std::vector<Finished> finished_;
  std::vector<MemorySample> memory_;

  PreB pre_b_state_ = PreB::Down;
  Clock::time_point pre_b_back_at_, restore_at_;
  bool killed_b_ = false, stalled_ = false, finishing_ = false, fake_hello_ = false;
  std::unique_ptr<protocol::RouterLink> fake_;
  struct Reclaim {
    int pid;
    Clock::time_point deadline;
  };
  std::optional<Reclaim> reclaim_;

  int runs_b_ = 0, kills_ = 0, stops_ = 0, reclaims_ = 0, interact_restarts_ = 0, stalls_ = 0, resets_ = 0;
  int garbage_a_ = 0, garbage_b_ = 0, garbage_interact_ = 0, fake_peers_ = 0, interact_saw_garbage_ = 0;
  int sockets_left_ = 0, shm_frames_ = 0, split_checked_ = 0, full_checked_ = 0, wrong_frames_ = 0;
};

TEST(Chaos, SoakWithKillsRestartsLinkCutsAndMalformedMessages) {
  const double seconds = env_number("SPLITRAY_SOAK_SECONDS", 120);
  const auto seed = static_cast<std::uint64_t>(env_number("SPLITRAY_SOAK_SEED", 1));
  std::printf("[chaos] soak of %.0f s, seed %llu (replay: SPLITRAY_SOAK_SECONDS=%.0f SPLITRAY_SOAK_SEED=%llu)\n",
              seconds, static_cast<unsigned long long>(seed), seconds, static_cast<unsigned long long>(seed));
  std::fflush(stdout);
  Soak soak(seconds, seed);
  soak.run();
  soak.compare_frames();
  soak.report();
  soak.expect_memory_flat();
  soak.expect_sessions_used_the_precompute_nodes();
}

// What the soak found, each on its own, small and deterministic.

// Runs `script` against `endpoint` (and the ring `shm`) and checks its exact frames
// against the full trace; returns how many were split frames.
int expect_session_exact(const test::TempDir& tmp, const std::string& name, const json& script,
                         const std::string& endpoint, const std::string& shm) {
  InteractRun run(name, tmp, script, endpoint, shm);
  EXPECT_EQ(run.proc->wait(60.0), 0) << run.proc->err();
  const std::string full = tmp.file(name + "_full");
  const auto r = test::run_process({kInteract, "--headless", "--size", kChaosSize, "--script", run.script,
                                    "--out", full, "--mode", "full", "--threads", "2", "--max-spp", "1"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  const json stats = json::parse(test::read_text(run.out + "/stats.json"))["frames"];
  int split = 0;
  std::vector<int> wrong;
  for (std::size_t i = 0; i < stats.size(); ++i) {
    if (stats[i]["mode"] == "warped") continue;
    split += stats[i]["mode"] == "split";
    const float d = max_abs_diff(read_exr(frame_file(run.out, static_cast<int>(i))), read_exr(frame_file(full, static_cast<int>(i))));
    if (d > kTolerance) {
      if (wrong.empty()) ADD_FAILURE() << name << ", frame " << i << " differs by " << d << ": " << stats[i].dump();
      wrong.push_back(static_cast<int>(i));
    }
  }
  EXPECT_TRUE(wrong.empty()) << name << ": " << wrong.size() << " exact frames differ from the full trace, frames "
                             << wrong.front() << ".." << wrong.back();
  return split;
}

// Two sessions one after the other, each with one view state (version 1 in both), against
// one precompute node over shared memory: the second must not take the first one's frame,
// still in the ring, for its own.
TEST(Chaos, ANewSessionDoesNotTakeTheLastSessionsFrameFromTheRing) {
  test::TempDir tmp;
  const std::string endpoint = "ipc://" + tmp.file("link"), shm = "/splitray-chaos-ring-" + std::to_string(::getpid());
  test::Background pre(precompute_args(endpoint, shm));
  auto still = [](json first, int frames) {
    json f = json::array({std::move(first)});
    while (static_cast<int>(f.size()) < frames) f.push_back(json::object());
    return json{{"frames", f}};
  };
  EXPECT_GT(expect_session_exact(tmp, "first", still({{"select", {"door"}}}, 20), endpoint, shm), 0);
  EXPECT_GT(expect_session_exact(tmp, "second",
                                 still({{"select", {"glass_ball"}}, {"camera", {{"eye", {6.0, 3.5, 5.0}}}}}, 20),
                                 endpoint, shm),
            0);
  pre.signal(SIGTERM);
  expect_exit(pre, 0, "precompute node");
}

// A clean exit leaves no socket file behind (a restart would replace it, but nothing else
// removes it).
TEST(Chaos, ACleanExitRemovesTheIpcSocketFile) {
  test::TempDir tmp;
  const std::string path = tmp.file("link");
  test::Background pre(precompute_args("ipc://" + path));
  for (int i = 0; i < 500 && !std::filesystem::exists(path); ++i) std::this_thread::sleep_for(10ms);
  ASSERT_TRUE(std::filesystem::exists(path)) << pre.err();
  pre.signal(SIGTERM);
  expect_exit(pre, 0, "precompute node");
  EXPECT_FALSE(std::filesystem::exists(path)) << "the socket file outlived its precompute node";
}

// A precompute node killed with its ring in /dev/shm, restarted, and stopped before any
// interact node came: nothing of either is left.
TEST(Chaos, ARestartedPrecomputeNodeRemovesTheRingItsKilledPredecessorLeft) {
  test::TempDir tmp;
  const std::string endpoint = "ipc://" + tmp.file("link"), shm = "/splitray-chaos-stale-" + std::to_string(::getpid());
  {
    test::Background pre(precompute_args(endpoint, shm));
    json frames = json::array({{{"select", {"door"}}}});
    for (int i = 0; i < 10; ++i) frames.push_back(json::object());
    InteractRun run("s", tmp, json{{"frames", frames}}, endpoint, shm);
    ASSERT_EQ(run.proc->wait(60.0), 0) << run.proc->err();
    ASSERT_TRUE(std::filesystem::exists("/dev/shm" + shm));
    pre.signal(SIGKILL);
    expect_exit(pre, -1, "precompute node, killed");
  }
  test::Background again(precompute_args(endpoint, shm));
  std::this_thread::sleep_for(1s);
  again.signal(SIGTERM);
  expect_exit(again, 0, "precompute node, restarted");
  const bool left = std::filesystem::exists("/dev/shm" + shm);
  EXPECT_FALSE(left) << "the killed node's ring " << shm << " outlived its successor";
  if (left) ::shm_unlink(shm.c_str());
}

}  // namespace
}  // namespace splitray
