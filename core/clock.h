// The one clock that messages and logs carry: the steady clock, in nanoseconds since its
// epoch (a host's boot, on Linux). Comparable between processes of one host only.
#pragma once

#include <chrono>
#include <cstdint>

namespace splitray {

inline std::uint64_t now_ns() {
  return static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
          .count());
}

}  // namespace splitray
