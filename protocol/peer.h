// The timing of a peer session (protocol/README.md, "Session"), each rule's number once:
// both nodes, and a wall's state owner, take them from here.
#pragma once

#include <chrono>
#include <cstdint>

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

}  // namespace splitray::protocol
