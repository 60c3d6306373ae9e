// Head tracking from an ART DTrack2 stream (the usual tracker of CAVEs): the ASCII UDP
// datagrams it sends, the subset splitray reads, and the check every head pose passes
// before a wall's state owner publishes it (docs/walls.md, "Tracking").
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <glm/glm.hpp>

#include "interact_node/script.h"
#include "protocol/peer.h"

namespace splitray {

struct WallConfig;

// One standard body of a datagram's "6d" line: its id, its position (the tracker's unit,
// mm) and its rotation (columns: the body's axes in tracker coordinates).
struct TrackedBody {
  int id = 0;
  float quality = 0.0f;
  glm::vec3 position{0.0f};
  glm::mat3 rotation{1.0f};
};

// The "6d" bodies of one datagram. Lines of other kinds (fr, ts, 6df, 3d, ...) are skipped;
// a 6d line that does not parse, or a body with a number that is not finite, throws
// splitray::Error naming what is wrong (the datagram is then dropped, not half used).
std::vector<TrackedBody> parse_dtrack(const std::string& datagram);

// The head pose of a tracked body in room coordinates: position and right axis (the
// body's +x) through the wall file's tracker transform.
HeadPose head_of(const TrackedBody& body, const glm::mat4& tracker_to_room);

// What makes a head pose unusable for `wall` ("is not finite", "lies in the plane of screen
// 'front'", "is 40 m from the screens"), or empty.
std::string head_problem(const WallConfig& wall, const HeadPose& head);

// A UDP socket on `port` (0: any free one) of this host, read by a thread of its own;
// the newest good pose of body `body` is kept. Bad datagrams are counted, each kind of
// problem logged once.
class TrackerListener {
 public:
  // `endpoint`: udp://:PORT or udp://HOST:PORT (the address to bind). DTrack is not
  // authenticated: an address other than loopback (every interface, for udp://:PORT) needs
  // `allow_remote`. Throws on a bad endpoint or a port that cannot be bound.
  TrackerListener(const std::string& endpoint, int body, glm::mat4 tracker_to_room, const WallConfig& wall,
                  std::ostream& log, bool allow_remote = false);
  ~TrackerListener();
  TrackerListener(const TrackerListener&) = delete;
  TrackerListener& operator=(const TrackerListener&) = delete;

  int port() const { return port_; }
  // The newest pose that passed the check, with a serial that grows with each new one.
  std::optional<std::pair<std::uint64_t, HeadPose>> latest() const;
  std::uint64_t refused() const { return refused_; }

 private:
  void run();

  int fd_ = -1, port_ = 0, body_ = 0;
  glm::mat4 to_room_;
  const WallConfig& wall_;
  std::ostream& log_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> refused_{0};
  mutable std::mutex mutex_;
  std::optional<std::pair<std::uint64_t, HeadPose>> latest_;
  protocol::SaidOnce said_;  // problems, each kind said once (under mutex_)
  std::thread thread_;
};

}  // namespace splitray
