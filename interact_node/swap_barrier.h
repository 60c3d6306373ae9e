// The state owner's side of a wall's swap barrier: views say Ready for a state version
// on a ROUTER next to the state bus; the owner publishes Swap for a version once every
// view it waits for is ready for it (or a later one), or its deadline has passed. A view
// that missed a deadline is logged, not waited for until it says Ready again, so that one
// slow or dead view never freezes the wall (docs/walls.md).
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <iosfwd>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "interact_node/wall.h"
#include "protocol/messages.h"
#include "protocol/peer.h"

namespace splitray {

namespace protocol {
class RouterLink;
struct CurveServer;
}  // namespace protocol

// The versions whose record report() keeps, newest: a tracked head makes a version a
// tracker frame (60 a second), so a day's records would not fit; older ones are counted.
inline constexpr std::size_t kBarrierVersionsKept = 4096;
// A view's shown time further than this from the owner's clock is refused (a minute: the
// hosts of a wall agree to milliseconds with NTP or PTP).
inline constexpr std::uint64_t kMaxClockOffsetNs = 60'000'000'000ull;

class SwapBarrier {
 public:
  // Binds `endpoint`; throws splitray::Error in one line if it cannot.
  SwapBarrier(const std::string& endpoint, bool allow_remote, const protocol::CurveServer* curve,
              const protocol::Limits& limits, std::vector<WallView> views, std::chrono::milliseconds timeout,
              std::ostream& log);
  ~SwapBarrier();

  // A state version was published now.
  void published(std::uint64_t version);
  // Reads the views' messages; the newest version to swap now, if any.
  std::optional<std::uint64_t> poll();
  // Per version: how long the swap waited, the views ready in time and late, when each
  // view showed it (its realtime clock) and the skew between them.
  nlohmann::json report() const;

 private:
  struct Version {
    std::chrono::steady_clock::time_point published;
    double waited_ms = -1.0;  // until its Swap (-1: none yet)
    std::vector<std::uint32_t> late;
    std::map<std::uint32_t, std::uint64_t> shown_ns;  // by view id
  };
  std::unique_ptr<protocol::RouterLink> link_;
  protocol::Limits limits_;
  std::vector<WallView> views_;
  std::chrono::milliseconds timeout_;
  std::ostream& log_;
  std::set<std::string> peers_;                    // said hello
  std::map<std::uint32_t, std::uint64_t> ready_;   // the newest version each view is ready for
  std::set<std::uint32_t> waiting_;                // the views a swap waits for
  std::deque<std::uint64_t> pending_;              // published, not yet swapped, oldest first
  std::map<std::uint64_t, Version> versions_;
  std::uint64_t dropped_ = 0;
  std::uint64_t forgotten_ = 0;  // versions whose records were let go (kBarrierVersionsKept)
  std::uint64_t newest_ = 0;  // the newest version published
  protocol::SaidOnce said_;
};

}  // namespace splitray
