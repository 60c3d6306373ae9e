#include "protocol/peer.h"

#include <algorithm>
#include <ostream>

#include "core/clock.h"

namespace splitray::protocol {

bool Every::due(PeerClock::time_point now) {
  if (last_ && now - *last_ < period_) return false;
  last_ = now;
  return true;
}

std::optional<Heartbeat> Heartbeats::due(PeerClock::time_point now) {
  if (!every_.due(now)) return std::nullopt;
  return Heartbeat{++seq_, steady_ns(now)};
}

bool PeerSession::gone(PeerClock::time_point now) {
  if (!open_ || !silent(now)) return false;
  open_ = false;
  return true;
}

bool PeerSession::unanswered(PeerClock::time_point now) {
  if (opened_ever_ || said_unanswered_ || now - started_ <= kPeerSilence) return false;
  said_unanswered_ = true;
  return true;
}

void PeerSession::grant(std::uint32_t frames) {
  credit_ = static_cast<std::uint32_t>(std::min<std::uint64_t>(std::uint64_t{credit_} + frames, kMaxCredit));
}

void PeerSession::spend() {
  if (credit_ > 0) --credit_;
}

bool SaidOnce::say(const std::string& kind, const std::string& line) {
  if (said_.contains(kind)) {
    ++unsaid_;
    return false;
  }
  if (said_.size() >= kMaxKinds) {
    if (unsaid_past_limit_++ == 0)
      log_ << who_ << ": more than " << kMaxKinds << " kinds of problem; the rest are counted, not logged" << std::endl;
    ++unsaid_;
    return false;
  }
  said_.insert(kind);
  log_ << who_ << ": " << line << std::endl;
  return true;
}

void SaidOnce::dropped(const DecodeError& e) {
  const std::string kind = kind_name(e.kind());
  say("drop:" + kind,
      "dropped a message: " + kind + ": " + e.what() + " (more of this kind are counted, not logged)");
}

}  // namespace splitray::protocol
