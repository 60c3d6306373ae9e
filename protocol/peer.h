// The timing of a peer session (protocol/README.md, "Session"), each rule's number once,
// and the book-keeping that follows those rules: when to say hello (again), when to beat,
// when a peer is silent, the credit a sender holds, and what was said once in the log.
// Both nodes and a wall's state owner take them from here. Nothing here sends: a node asks
// what is due at `now` and sends it itself, so the rules run on any clock (tests use a
// made-up one).
#pragma once

#include <chrono>
#include <cstdint>
#include <iosfwd>
#include <optional>
#include <set>
#include <string>

#include "protocol/messages.h"

namespace splitray::protocol {

// A hello not yet answered is said again this often (a message to a peer that is not
// connected yet is dropped, not queued); a wall's state owner repeats its hello and state
// this often for views that join late.
inline constexpr std::chrono::milliseconds kHelloRepeat{250};
// Each side sends a heartbeat this often.
inline constexpr std::chrono::milliseconds kHeartbeatInterval{250};
// A peer heard from for this long is gone: the interact node renders on its own (and
// says hello again), the precompute node forgets it.
inline constexpr std::chrono::seconds kPeerSilence{3};
// The most frame credit a precompute node keeps for a peer.
inline constexpr std::uint32_t kMaxCredit = 8;

using PeerClock = std::chrono::steady_clock;

// Something done every `period`: due when first asked, then each time a period has passed
// since it was last done.
class Every {
 public:
  explicit Every(PeerClock::duration period) : period_(period) {}
  // Whether it is due at `now`; if it is, it counts as done at `now`.
  bool due(PeerClock::time_point now);
  // Done at `now` out of turn: the next is due a period later.
  void done(PeerClock::time_point now) { last_ = now; }

 private:
  PeerClock::duration period_;
  std::optional<PeerClock::time_point> last_;
};

// A node's heartbeats: one every kHeartbeatInterval, `seq` counting up from 1, `sent_ns`
// the steady clock at `now`.
class Heartbeats {
 public:
  std::optional<Heartbeat> due(PeerClock::time_point now);

 private:
  Every every_{kHeartbeatInterval};
  std::uint64_t seq_ = 0;
};

// One side's session with one peer. The interact node keeps one for its precompute node:
// it says hello until the session is open and reopens it when the peer goes silent or
// restarts. The precompute node keeps one for each interact node: open once the peer has
// said hello, forgotten when silent, and the frame credit the peer granted.
class PeerSession {
 public:
  // Started at `now`, which counts as heard from (a peer whose first message made it) and
  // as the start for unanswered().
  explicit PeerSession(PeerClock::time_point now) : started_(now), heard_(now) {}

  // The handshake is done: the peer said hello (the precompute node) or answered ours
  // (the interact node).
  void open() { open_ = opened_ever_ = true; }
  // Over: the peer went silent, or restarted and must say hello again.
  void close() { open_ = false; }
  bool is_open() const { return open_; }

  // Whether to say hello at `now`: the session is not open and kHelloRepeat has passed
  // since the last hello (if so, it counts as said at `now`).
  bool hello_due(PeerClock::time_point now) { return !open_ && hello_.due(now); }
  // A hello said out of turn at `now` (a peer's unasked hello answered).
  void hello_sent(PeerClock::time_point now) { hello_.done(now); }

  // A message came from the peer at `now`.
  void heard(PeerClock::time_point now) { heard_ = now; }
  // Nothing heard from the peer for more than kPeerSilence.
  bool silent(PeerClock::time_point now) const { return now - heard_ > kPeerSilence; }
  // The session is open and the peer silent: closes it; true the once it does.
  bool gone(PeerClock::time_point now);
  // Never opened since the start, more than kPeerSilence ago: true once (say so once).
  bool unanswered(PeerClock::time_point now);

  // The peer grants `frames` more frames of credit; more than kMaxCredit is not kept.
  void grant(std::uint32_t frames);
  bool has_credit() const { return credit_ > 0; }
  std::uint32_t credit() const { return credit_; }
  // A frame was sent on one credit (has_credit() was true).
  void spend();

 private:
  PeerClock::time_point started_, heard_;
  Every hello_{kHelloRepeat};
  bool open_ = false, opened_ever_ = false, said_unanswered_ = false;
  std::uint32_t credit_ = 0;
};

// What a node says about its peers once: the first line of each kind is logged, as
// "<who>: <line>", the rest left unsaid and counted. Bounded whatever the input: a kind
// may hold the bad value itself, so at most kMaxKinds kinds are remembered; past them one
// line says so and every further line is counted only.
class SaidOnce {
 public:
  static constexpr std::size_t kMaxKinds = 32;
  SaidOnce(std::ostream& log, std::string who) : log_(log), who_(std::move(who)) {}
  // Logs `line` if nothing of `kind` was said before (and kinds are left); true if it did.
  bool say(const std::string& kind, const std::string& line);
  // A message that failed decode(): the first of its kind is said, with the reason.
  void dropped(const DecodeError& e);
  // Lines not logged: of a kind said before, or past kMaxKinds.
  std::uint64_t unsaid() const { return unsaid_; }

 private:
  std::ostream& log_;
  std::string who_;
  std::set<std::string> said_;
  std::uint64_t unsaid_ = 0, unsaid_past_limit_ = 0;
};

}  // namespace splitray::protocol
