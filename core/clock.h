// The one clock that messages and logs carry: the steady clock, in nanoseconds since its
// epoch (a host's boot, on Linux). Comparable between processes of one host only.
#pragma once

#include <chrono>
#include <cstdint>

namespace splitray {

// A time point of the steady clock in the nanoseconds that messages carry.
inline std::uint64_t steady_ns(std::chrono::steady_clock::time_point t) {
  return static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count());
}

inline std::uint64_t now_ns() { return steady_ns(std::chrono::steady_clock::now()); }

}  // namespace splitray
