#include "interact_node/swap_barrier.h"

#include <algorithm>
#include <ostream>

#include "core/error.h"
#include "protocol/zmq_link.h"

namespace splitray {

namespace {
using Clock = std::chrono::steady_clock;
}  // namespace

SwapBarrier::SwapBarrier(const std::string& endpoint, bool allow_remote, const protocol::CurveServer* curve,
                         const protocol::Limits& limits, std::vector<WallView> views, std::chrono::milliseconds timeout,
                         std::ostream& log)
    : link_(std::make_unique<protocol::RouterLink>(endpoint, allow_remote, curve,
                                                   [&log](const std::string& why) {
                                                     log << "interact_node: swap barrier: " << why << std::endl;
                                                   })),
      limits_(limits), views_(std::move(views)), timeout_(timeout), log_(log), said_(log, "interact_node: swap barrier") {}

SwapBarrier::~SwapBarrier() = default;

void SwapBarrier::published(std::uint64_t version) {
  newest_ = std::max(newest_, version);
  pending_.push_back(version);
  versions_[version].published = Clock::now();
  for (; versions_.size() > kBarrierVersionsKept; ++forgotten_) versions_.erase(versions_.begin());
}

std::optional<std::uint64_t> SwapBarrier::poll() {
  while (auto r = link_->receive(std::chrono::milliseconds(0))) {
    try {
      protocol::Message m = protocol::decode(r->bytes, limits_);
      if (const auto* hello = std::get_if<protocol::Hello>(&m)) {
        // A view's node says hello as an interact node (docs/walls.md); no other role takes part.
        if (hello->role != protocol::Role::Interact) throw Error("a hello from a node that is not a view");
        peers_.insert(r->peer);
      } else if (const auto* ready = std::get_if<protocol::ReadyMsg>(&m)) {
        if (!peers_.contains(r->peer)) throw Error("a Ready before the view's hello");
        if (ready->view >= views_.size()) throw Error("a Ready from a view that is not one of the wall's");
        // Ready for a version not published yet would let every later version swap at once.
        if (ready->version > newest_)
          throw Error("a Ready for a version not published yet (the newest is " + std::to_string(newest_) + ")");
        ready_[ready->view] = std::max(ready_[ready->view], ready->version);
        waiting_.insert(ready->view);
        if (ready->shown_version != 0)
          if (auto it = versions_.find(ready->shown_version); it != versions_.end()) {
            // A view's clock far from this one's is no synchronised wall's (or not a clock):
            // its time is left out of the skews rather than make them years.
            const auto now_ns = static_cast<std::uint64_t>(
                std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
                    .count());
            const std::uint64_t off = now_ns > ready->shown_ns ? now_ns - ready->shown_ns : ready->shown_ns - now_ns;
            if (off > kMaxClockOffsetNs) throw Error("a Ready whose shown time is over a minute from this host's clock");
            it->second.shown_ns[ready->view] = ready->shown_ns;
          }
      }
    } catch (const std::exception& e) {
      ++dropped_;
      const std::string why = one_line(e.what());
      said_.say(why, "dropped a message: " + why + " (more are counted, not logged)");
    }
  }
  std::optional<std::uint64_t> swap;
  while (!pending_.empty()) {
    const std::uint64_t v = pending_.front();
    Version& rec = versions_[v];
    const bool all = !waiting_.empty() &&
                     std::all_of(waiting_.begin(), waiting_.end(), [&](std::uint32_t w) { return ready_[w] >= v; });
    const bool overdue = Clock::now() - rec.published >= timeout_;
    if (!all && !overdue) break;
    if (!all) {
      for (std::uint32_t w : std::set<std::uint32_t>(waiting_))
        if (ready_[w] < v) {
          rec.late.push_back(w);
          waiting_.erase(w);  // until its next Ready
          log_ << "interact_node: swap barrier: view '" << views_[w].name << "' was not ready for version " << v
               << " within " << timeout_.count() << " ms: swapped without it" << std::endl;
        }
    }
    rec.waited_ms = std::chrono::duration<double, std::milli>(Clock::now() - rec.published).count();
    pending_.pop_front();
    swap = v;
  }
  return swap;
}

nlohmann::json SwapBarrier::report() const {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& [v, rec] : versions_) {
    nlohmann::json j{{"version", v}, {"waited_ms", rec.waited_ms}};
    nlohmann::json late = nlohmann::json::array(), shown = nlohmann::json::object();
    for (std::uint32_t w : rec.late) late.push_back(views_[w].name);
    std::uint64_t lo = UINT64_MAX, hi = 0;
    for (const auto& [w, t] : rec.shown_ns) {
      shown[views_[w].name] = t;
      lo = std::min(lo, t);
      hi = std::max(hi, t);
    }
    j["late"] = late;
    j["shown_ns"] = shown;
    // The spread of the views' swaps, by their clocks (across hosts, as close as the
    // hosts' clocks agree: PTP or NTP).
    if (rec.shown_ns.size() >= 2) j["skew_ms"] = static_cast<double>(hi - lo) / 1e6;
    out.push_back(j);
  }
  return {{"swap_timeout_ms", timeout_.count()}, {"dropped", dropped_}, {"versions_not_kept", forgotten_},
          {"versions", out}};
}

}  // namespace splitray
