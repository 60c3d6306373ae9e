// Where a frame's G-buffer of R came from: the interact node's own precompute, or a
// precompute node over a ZeroMQ link (tcp, ipc) or through the shared-memory ring.
#pragma once

#include <string_view>

namespace splitray::protocol {

enum class Transport { Self, Tcp, Ipc, Shm };

// "self", "tcp", "ipc", "shm": as stats.json and the overlay say it.
constexpr const char* to_string(Transport t) {
  switch (t) {
    case Transport::Self: return "self";
    case Transport::Tcp: return "tcp";
    case Transport::Ipc: return "ipc";
    case Transport::Shm: return "shm";
  }
  return "?";
}

// The kind of a ZeroMQ endpoint's link: ipc:// or (any other) tcp.
constexpr Transport link_transport(std::string_view endpoint) {
  return endpoint.starts_with("ipc://") ? Transport::Ipc : Transport::Tcp;
}

}  // namespace splitray::protocol
