#include "interact_node/tracker.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <ostream>
#include <sstream>

#include "core/camera.h"
#include "core/error.h"
#include "interact_node/wall.h"

namespace splitray {

namespace {

// A head farther than this many times the screens' extent from their centre is not in
// the room: a tracker that lost its calibration, or a body id of something else.
constexpr float kMaxHeadDistance = 10.0f;
// The largest datagram read; DTrack2's are a few hundred bytes a body.
constexpr std::size_t kMaxDatagram = 64 * 1024;
// How often the reading thread looks whether it should stop.
constexpr int kPollMs = 50;

// The numbers between '[' and ']' at `pos`, which moves past the ']'.
std::vector<float> bracket(const std::string& line, std::size_t& pos, std::size_t count, const std::string& what) {
  pos = line.find('[', pos);
  const std::size_t end = pos == std::string::npos ? pos : line.find(']', pos);
  if (end == std::string::npos) throw Error(what + ": a '[' block is missing or not closed");
  std::istringstream in(line.substr(pos + 1, end - pos - 1));
  std::vector<float> v;
  std::string word;
  while (in >> word) {
    float x = 0.0f;
    const auto [p, ec] = std::from_chars(word.data(), word.data() + word.size(), x);
    if (ec != std::errc() || p != word.data() + word.size() || !std::isfinite(x))
      throw Error(what + ": '" + word + "' is not a finite number");
    v.push_back(x);
  }
  if (v.size() != count)
    throw Error(what + ": a block of " + std::to_string(v.size()) + " numbers, not " + std::to_string(count));
  pos = end + 1;
  return v;
}

}  // namespace

std::vector<TrackedBody> parse_dtrack(const std::string& datagram) {
  std::vector<TrackedBody> bodies;
  std::istringstream lines(datagram);
  std::string line;
  while (std::getline(lines, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.rfind("6d ", 0) != 0) continue;  // fr, ts, 6df, 6dmt, 3d, ...: not read
    std::istringstream head(line.substr(3));
    int n = -1;
    if (!(head >> n) || n < 0 || n > 1000) throw Error("DTrack 6d line: no body count");
    std::size_t pos = line.find('[');
    for (int i = 0; i < n; ++i) {
      const std::string what = "DTrack 6d body " + std::to_string(i);
      const std::vector<float> id = bracket(line, pos, 2, what);
      const std::vector<float> p = bracket(line, pos, 6, what);
      const std::vector<float> r = bracket(line, pos, 9, what);
      // A body id is a small whole number (DTrack counts them from 0); anything else would
      // be an undefined conversion.
      if (!(id[0] >= 0.0f && id[0] <= 1.0e6f) || id[0] != std::floor(id[0]))
        throw Error(what + ": id " + std::to_string(id[0]) + " is not a body number");
      TrackedBody b;
      b.id = static_cast<int>(id[0]);
      b.quality = id[1];
      b.position = {p[0], p[1], p[2]};
      // DTrack writes the rotation matrix column by column, as glm stores one.
      for (int c = 0; c < 3; ++c)
        for (int k = 0; k < 3; ++k) b.rotation[c][k] = r[static_cast<std::size_t>(3 * c + k)];
      bodies.push_back(b);
    }
  }
  return bodies;
}

HeadPose head_of(const TrackedBody& body, const glm::mat4& to_room) {
  HeadPose h;
  h.position = glm::vec3(to_room * glm::vec4(body.position, 1.0f));
  const glm::vec3 right = glm::mat3(to_room) * body.rotation[0];
  h.right = glm::dot(right, right) > 0.0f ? glm::normalize(right) : right;
  return h;
}

std::string head_problem(const WallConfig& wall, const HeadPose& head) {
  auto finite = [](const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); };
  if (!finite(head.position) || !finite(head.right)) return "is not finite";
  if (!(std::abs(glm::length(head.right) - 1.0f) < 1e-3f)) return "has no right axis";
  Bounds screens;
  for (const WallScreen& s : wall.screens) {
    screens.add(s.screen.lower_left);
    screens.add(s.screen.lower_right);
    screens.add(s.screen.upper_left);
    screens.add(s.screen.lower_right + s.screen.upper_left - s.screen.lower_left);
  }
  const float extent = glm::length(screens.extent());
  if (const float d = glm::length(head.position - screens.center()); d > kMaxHeadDistance * extent) {
    std::ostringstream why;
    why << "is " << d << " from the screens' centre, more than " << kMaxHeadDistance << " times their extent";
    return why.str();
  }
  for (const WallView& v : wall_views(wall))
    if (const std::string p = camera_problem(view_camera(wall, v, head)); !p.empty())
      return "gives view '" + v.name + "' a camera that " + p;
  return "";
}

TrackerListener::TrackerListener(const std::string& endpoint, int body, glm::mat4 to_room, const WallConfig& wall,
                                 std::ostream& log, bool allow_remote)
    : body_(body), to_room_(to_room), wall_(wall), log_(log), said_(log, "interact_node: tracker") {
  const std::string prefix = "udp://";
  const auto colon = endpoint.rfind(':');
  if (endpoint.rfind(prefix, 0) != 0 || colon == std::string::npos || colon < prefix.size())
    throw Error("--tracker expects udp://:PORT or udp://HOST:PORT, got '" + endpoint + "'");
  const std::string host = endpoint.substr(prefix.size(), colon - prefix.size()), port = endpoint.substr(colon + 1);
  int p = -1;
  const auto [end, ec] = std::from_chars(port.data(), port.data() + port.size(), p);
  if (ec != std::errc() || end != port.data() + port.size() || p < 0 || p > 65535)
    throw Error("--tracker: port '" + port + "' is not 0..65535");
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(p));
  addr.sin_addr.s_addr = htonl(INADDR_ANY);
  if (!host.empty() && host != "*" && inet_pton(AF_INET, host.c_str(), &addr.sin_addr) != 1)
    throw Error("--tracker: '" + host + "' is not an IPv4 address");
  if (!allow_remote && (ntohl(addr.sin_addr.s_addr) >> 24) != 127)
    throw Error("--tracker " + endpoint + " listens " +
                (addr.sin_addr.s_addr == htonl(INADDR_ANY) ? std::string("on every interface") : "beyond this host") +
                ", and any host could move the head (DTrack is not authenticated): add --allow-remote, or name "
                "udp://127.0.0.1:" + port + " for a tracker on this host");
  fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (fd_ < 0) throw Error(std::string("--tracker: cannot open a UDP socket: ") + std::strerror(errno));
  timeval tv{0, kPollMs * 1000};
  ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd_);
    throw Error("--tracker: cannot bind " + endpoint + ": " + why);
  }
  socklen_t len = sizeof addr;
  ::getsockname(fd_, reinterpret_cast<sockaddr*>(&addr), &len);
  port_ = ntohs(addr.sin_port);
  thread_ = std::thread([this] { run(); });
}

TrackerListener::~TrackerListener() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  if (fd_ >= 0) ::close(fd_);
}

std::optional<std::pair<std::uint64_t, HeadPose>> TrackerListener::latest() const {
  std::lock_guard lock(mutex_);
  return latest_;
}

void TrackerListener::run() {
  std::string buf(kMaxDatagram, '\0');
  std::uint64_t serial = 0;
  auto refuse = [&](const std::string& why) {
    ++refused_;
    std::lock_guard lock(mutex_);
    said_.say(why, why + " (refused; said once)");
  };
  while (!stop_) {
    const ssize_t n = ::recv(fd_, buf.data(), buf.size(), 0);
    if (n <= 0) continue;  // the poll's timeout, or nothing
    std::vector<TrackedBody> bodies;
    try {
      bodies = parse_dtrack(buf.substr(0, static_cast<std::size_t>(n)));
    } catch (const Error& e) {
      refuse(std::string("a datagram that does not parse: ") + e.what());
      continue;
    }
    for (const TrackedBody& b : bodies) {
      if (b.id != body_) continue;
      const HeadPose head = head_of(b, to_room_);
      if (const std::string p = head_problem(wall_, head); !p.empty()) {
        refuse("a head pose that " + p);
        continue;
      }
      std::lock_guard lock(mutex_);
      latest_ = std::make_pair(++serial, head);
    }
  }
}

}  // namespace splitray
