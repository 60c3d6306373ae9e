// The ZeroMQ links between the nodes, over tcp or ipc: bytes in, bytes out, never
// blocking. The precompute node binds a ROUTER (several interact nodes may connect); an
// interact node connects a DEALER. A projection wall's state owner binds a PUB that every
// wall's interact node subscribes to. What the bytes mean is messages.h's business.
// Every socket refuses a message over kMaxMessageBytes (messages.h) before reading it. A
// bound ipc path must be free, or a socket nobody listens on: an existing file or a live
// node's socket is refused, never replaced.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <functional>
#include <string>
#include <vector>

namespace splitray::protocol {

// A received message: its bytes stay valid as long as `owner` lives (zero copy).
struct Received {
  std::string peer;  // the sender (ROUTER side); empty on the DEALER side
  std::shared_ptr<const void> owner;
  std::span<const std::uint8_t> bytes;
};

// CURVE (authentication and encryption over tcp): keys as 40-character Z85 text.
struct CurveKeys {
  std::string public_key, secret_key;
};
CurveKeys make_curve_keys();
// A key file: two lines, "public KEY" and "secret KEY" (or only the first, for a
// public key handed to the other side). Throws Error naming the file.
CurveKeys read_curve_keys(const std::string& path);
void write_curve_keys(const std::string& path, const CurveKeys& keys, bool with_secret);
// A new key pair: `path` (secret, readable by its owner alone) and `path`.pub. Refused,
// before either is written, where either path exists (a file, a folder, a symbolic link):
// a pair is never replaced, as the .pub files deployed would stop matching it.
void make_curve_key_files(const std::string& path);

// The server's side: its key pair, and the clients' public keys it lets in (none: any
// client that knows the server's public key).
struct CurveServer {
  CurveKeys own;
  std::vector<std::string> allowed_clients;
};
// The client's side: its own key pair and the server's public key.
struct CurveClient {
  CurveKeys own;
  std::string server_key;
};
// From key files: this side's pair (which must hold its secret key), and the server's
// public key, or the public keys of the clients let in. Throw Error naming the file.
CurveServer load_curve_server(const std::string& keys_path, const std::vector<std::string>& allowed_paths = {});
CurveClient load_curve_client(const std::string& keys_path, const std::string& server_public_path);

// Checks an endpoint: tcp://HOST:PORT (PORT 0..65535, or 0 or * for any free port) or
// ipc://PATH. A tcp host other than loopback needs allow_remote (binding to another
// address is an explicit choice). Throws Error.
void check_endpoint(const std::string& endpoint, bool allow_remote);

class RouterLink {
 public:
  // With `curve`, only clients that complete a CURVE handshake (and whose key is allowed)
  // get through; each refusal is told to `on_refusal`, once per kind of refusal.
  explicit RouterLink(const std::string& endpoint, bool allow_remote = false, const CurveServer* curve = nullptr,
                      std::function<void(const std::string&)> on_refusal = {});
  ~RouterLink();
  RouterLink(const RouterLink&) = delete;
  RouterLink& operator=(const RouterLink&) = delete;

  // The next message, waiting at most `wait`; nullopt if none.
  std::optional<Received> receive(std::chrono::milliseconds wait);
  // False if the peer is gone or its queue is full: the message is dropped, not queued.
  bool send(const std::string& peer, std::span<const std::uint8_t> bytes);
  // The endpoint bound, as ZeroMQ reports it: the port that tcp://HOST:0 or :* got.
  std::string endpoint() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class DealerLink {
 public:
  explicit DealerLink(const std::string& endpoint, const CurveClient* curve = nullptr);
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

// One sender to many receivers (a wall's state to each of its views), newest first: a
// receiver that falls behind loses messages rather than queueing them.
class PublishLink {
 public:
  explicit PublishLink(const std::string& endpoint, bool allow_remote = false, const CurveServer* curve = nullptr,
                       std::function<void(const std::string&)> on_refusal = {});
  ~PublishLink();
  PublishLink(const PublishLink&) = delete;
  PublishLink& operator=(const PublishLink&) = delete;

  // To every subscriber connected now; never blocks.
  void publish(std::span<const std::uint8_t> bytes);
  // Subscribers present now: each subscription seen, less each ended (a subscriber gone).
  int subscriptions();
  // The endpoint bound, as ZeroMQ reports it (see RouterLink::endpoint).
  std::string endpoint() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class SubscribeLink {
 public:
  explicit SubscribeLink(const std::string& endpoint, const CurveClient* curve = nullptr);
  ~SubscribeLink();
  SubscribeLink(const SubscribeLink&) = delete;
  SubscribeLink& operator=(const SubscribeLink&) = delete;

  std::optional<Received> receive(std::chrono::milliseconds wait);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace splitray::protocol
