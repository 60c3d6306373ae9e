// The ZeroMQ links between the nodes, over tcp or ipc: bytes in, bytes out, never
// blocking. The precompute node binds a ROUTER (several interact nodes may connect); an
// interact node connects a DEALER. What the bytes mean is messages.h's business.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>

namespace splitray::protocol {

// A received message: its bytes stay valid as long as `owner` lives (zero copy).
struct Received {
  std::string peer;  // the sender (ROUTER side); empty on the DEALER side
  std::shared_ptr<const void> owner;
  std::span<const std::uint8_t> bytes;
};

// Checks an endpoint: tcp://HOST:PORT or ipc://PATH. A tcp host other than loopback
// needs allow_remote (binding to another address is an explicit choice). Throws Error.
void check_endpoint(const std::string& endpoint, bool allow_remote);

class RouterLink {
 public:
  explicit RouterLink(const std::string& endpoint, bool allow_remote = false);
  ~RouterLink();
  RouterLink(const RouterLink&) = delete;
  RouterLink& operator=(const RouterLink&) = delete;

  // The next message, waiting at most `wait`; nullopt if none.
  std::optional<Received> receive(std::chrono::milliseconds wait);
  // False if the peer is gone or its queue is full: the message is dropped, not queued.
  bool send(const std::string& peer, std::span<const std::uint8_t> bytes);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class DealerLink {
 public:
  explicit DealerLink(const std::string& endpoint);
  ~DealerLink();
  DealerLink(const DealerLink&) = delete;
  DealerLink& operator=(const DealerLink&) = delete;

  std::optional<Received> receive(std::chrono::milliseconds wait);
  // False if not connected or the queue is full (the message is dropped).
  bool send(std::span<const std::uint8_t> bytes);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace splitray::protocol
