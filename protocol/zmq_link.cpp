#include "protocol/zmq_link.h"

#include <algorithm>
#include <atomic>
#include <charconv>
#include <cstring>
#include <filesystem>
#include <set>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>
#include <utility>

#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <zmq.hpp>

#include "core/atomic_file.h"
#include "core/error.h"
#include "protocol/messages.h"

namespace splitray::protocol {

namespace {

// One context for the process; its I/O thread serves every socket.
zmq::context_t& context() {
  static zmq::context_t ctx(1);
  return ctx;
}

void common_options(zmq::socket_t& s) {
  s.set(zmq::sockopt::linger, 0);
  // Keep queues short: a slow link gets fewer, newer frames, not a backlog.
  s.set(zmq::sockopt::sndhwm, 4);
  s.set(zmq::sockopt::rcvhwm, 16);
  s.set(zmq::sockopt::reconnect_ivl, 100);
  s.set(zmq::sockopt::reconnect_ivl_max, 1000);
  // A peer that announces a bigger message is disconnected before ZeroMQ allocates it:
  // the decoder's own limit, so that nothing it would refuse is ever held in memory.
  s.set(zmq::sockopt::maxmsgsize, static_cast<std::int64_t>(kMaxMessageBytes));
}

std::optional<zmq::message_t> recv_part(zmq::socket_t& s) {
  zmq::message_t m;
  try {
    const auto r = s.recv(m, zmq::recv_flags::dontwait);
    if (!r) return std::nullopt;
  } catch (const zmq::error_t& e) {
    if (e.num() == EINTR) return std::nullopt;
    throw;
  }
  return m;
}

Received owned(std::string peer, zmq::message_t&& m) {
  auto msg = std::make_shared<zmq::message_t>(std::move(m));
  const auto* data = static_cast<const std::uint8_t*>(msg->data());
  const std::size_t size = msg->size();
  return Received{std::move(peer), std::shared_ptr<const void>(msg, msg.get()), {data, size}};
}

bool wait_readable(zmq::socket_t& s, std::chrono::milliseconds wait) {
  zmq::pollitem_t item{s.handle(), 0, ZMQ_POLLIN, 0};
  try {
    return zmq::poll(&item, 1, wait) > 0;
  } catch (const zmq::error_t& e) {
    if (e.num() == EINTR) return false;  // a signal (the stop request): the caller looks
    throw;
  }
}

void drain_more(zmq::socket_t& s) {
  while (s.get(zmq::sockopt::rcvmore)) recv_part(s);
}

// A message of one part from a socket without peer ids (DEALER, SUB).
std::optional<Received> receive_one(zmq::socket_t& s, std::chrono::milliseconds wait) {
  if (!wait_readable(s, wait)) return std::nullopt;
  auto body = recv_part(s);
  if (!body) return std::nullopt;
  drain_more(s);  // extra parts are not part of the protocol
  return owned({}, std::move(*body));
}

// ZeroMQ asks this handler (ZAP) whether a client that completed the CURVE handshake may
// connect. One per process, serving every RouterLink by its ZAP domain; it stops before
// the context does (statics die in reverse order of construction).
class ZapHandler {
 public:
  static ZapHandler& get() {
    static ZapHandler handler;
    return handler;
  }

  std::string add_domain(std::vector<std::string> allowed) {
    std::lock_guard lock(mutex_);
    const std::string domain = "splitray-" + std::to_string(++next_);
    domains_[domain].allowed = std::move(allowed);
    return domain;
  }
  void remove_domain(const std::string& domain) {
    std::lock_guard lock(mutex_);
    domains_.erase(domain);
  }
  std::vector<std::string> take_refusals(const std::string& domain) {
    std::lock_guard lock(mutex_);
    auto it = domains_.find(domain);
    if (it == domains_.end()) return {};
    return std::exchange(it->second.refusals, {});
  }

 private:
  struct Domain {
    std::vector<std::string> allowed;  // Z85 public keys; empty: any
    std::vector<std::string> refusals;
  };

  ZapHandler() : socket_(context(), zmq::socket_type::rep) {
    socket_.set(zmq::sockopt::linger, 0);
    socket_.bind("inproc://zeromq.zap.01");
    thread_ = std::thread([this] { serve(); });
  }
  ~ZapHandler() {
    stop_ = true;
    thread_.join();
  }

  void serve() {
    while (!stop_) {
      zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
      try {
        if (zmq::poll(&item, 1, std::chrono::milliseconds(100)) <= 0) continue;
      } catch (const zmq::error_t&) {
        continue;
      }
      // version, request id, domain, address, identity, mechanism, credentials...
      std::vector<zmq::message_t> parts;
      do {
        parts.emplace_back();
        if (!socket_.recv(parts.back(), zmq::recv_flags::dontwait)) break;
      } while (socket_.get(zmq::sockopt::rcvmore));
      if (parts.size() < 6) continue;
      const std::string domain = parts[2].to_string(), address = parts[3].to_string(), mechanism = parts[5].to_string();
      bool ok = false;
      std::string why = "an unknown CURVE key";
      if (mechanism == "CURVE" && parts.size() >= 7 && parts[6].size() == 32) {
        char z85[41];
        zmq_z85_encode(z85, static_cast<const std::uint8_t*>(parts[6].data()), 32);
        std::lock_guard lock(mutex_);
        auto it = domains_.find(domain);
        if (it != domains_.end()) {
          ok = it->second.allowed.empty() ||
               std::find(it->second.allowed.begin(), it->second.allowed.end(), z85) != it->second.allowed.end();
          if (!ok) it->second.refusals.push_back("refused a client from " + address + ": " + why);
        }
      } else {
        why = "no CURVE credentials";
      }
      const std::string status = ok ? "200" : "400";
      socket_.send(zmq::buffer(std::string("1.0")), zmq::send_flags::sndmore);
      socket_.send(parts[1], zmq::send_flags::sndmore);
      socket_.send(zmq::buffer(status), zmq::send_flags::sndmore);
      socket_.send(zmq::buffer(ok ? std::string("OK") : why), zmq::send_flags::sndmore);
      socket_.send(zmq::buffer(std::string()), zmq::send_flags::sndmore);
      socket_.send(zmq::buffer(std::string()), zmq::send_flags::none);
    }
  }

  zmq::socket_t socket_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::map<std::string, Domain> domains_;
  int next_ = 0;
};

void check_key(const std::string& key, const std::string& what) {
  std::uint8_t raw[32];
  if (key.size() != 40 || !zmq_z85_decode(raw, key.c_str()))
    throw Error(what + " is not a CURVE key (40 characters of Z85)");
}

}  // namespace

void check_endpoint(const std::string& e, bool allow_remote) {
  if (e.rfind("ipc://", 0) == 0) {
    if (e.size() <= 6) throw Error("endpoint '" + e + "' has no path");
    return;
  }
  if (e.rfind("tcp://", 0) != 0) throw Error("endpoint '" + e + "' must be tcp://HOST:PORT or ipc://PATH");
  const std::string rest = e.substr(6);
  const auto colon = rest.rfind(':');
  if (colon == std::string::npos || colon + 1 >= rest.size()) throw Error("endpoint '" + e + "' has no port");
  const std::string port = rest.substr(colon + 1);
  if (port != "*") {
    int n = -1;
    const auto [end, ec] = std::from_chars(port.data(), port.data() + port.size(), n);
    if (ec != std::errc() || end != port.data() + port.size() || n < 0 || n > 65535)
      throw Error("endpoint '" + e + "' has port '" + port + "': expected 0..65535 or * (0 and *: any free port)");
  }
  std::string host = rest.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  const bool loopback = host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
  if (!loopback && !allow_remote)
    throw Error("endpoint '" + e + "' is not on loopback; binding to another address needs --allow-remote");
}

CurveKeys make_curve_keys() {
  char pub[41], sec[41];
  if (zmq_curve_keypair(pub, sec) != 0) throw Error("cannot make CURVE keys: this ZeroMQ has no CURVE support");
  return {pub, sec};
}

CurveKeys read_curve_keys(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw Error(path + ": cannot open the key file");
  CurveKeys keys;
  std::string line;
  while (std::getline(f, line)) {
    std::istringstream words(line);
    std::string name, value;
    if (!(words >> name)) continue;
    if (!(words >> value)) throw Error(path + ": '" + name + "' has no key");
    if (name == "public")
      keys.public_key = value;
    else if (name == "secret")
      keys.secret_key = value;
    else
      throw Error(path + ": unknown entry '" + name + "' (expected public or secret)");
  }
  if (keys.public_key.empty()) throw Error(path + ": no public key");
  check_key(keys.public_key, path + ": the public key");
  if (!keys.secret_key.empty()) check_key(keys.secret_key, path + ": the secret key");
  return keys;
}

namespace {

CurveKeys own_keys(const std::string& path) {
  CurveKeys keys = read_curve_keys(path);
  if (keys.secret_key.empty()) throw Error(path + ": no secret key (is this the .pub file?)");
  return keys;
}

}  // namespace

CurveServer load_curve_server(const std::string& keys_path, const std::vector<std::string>& allowed_paths) {
  CurveServer server{own_keys(keys_path), {}};
  for (const std::string& f : allowed_paths) server.allowed_clients.push_back(read_curve_keys(f).public_key);
  return server;
}

CurveClient load_curve_client(const std::string& keys_path, const std::string& server_public_path) {
  return {own_keys(keys_path), read_curve_keys(server_public_path).public_key};
}

void write_curve_keys(const std::string& path, const CurveKeys& keys, bool with_secret) {
  std::string text = "public " + keys.public_key + "\n";
  if (with_secret) text += "secret " + keys.secret_key + "\n";
  write_file_atomically(path, text, with_secret ? FileAccess::OwnerOnly : FileAccess::Shared);
}

void make_curve_key_files(const std::string& path) {
  for (const std::string& p : {path, path + ".pub"}) {
    std::error_code ec;
    if (std::filesystem::symlink_status(p, ec).type() != std::filesystem::file_type::not_found)
      throw Error(p + ": exists; a key pair is never replaced (the .pub files deployed would stop matching): "
                      "remove it first or choose another name");
  }
  const CurveKeys keys = make_curve_keys();
  write_curve_keys(path, keys, true);
  write_curve_keys(path + ".pub", keys, false);
}

namespace {

// A bound socket's CURVE server side: its ZAP domain, and the handshake failures and
// refusals it tells once per kind. RouterLink and PublishLink share it.
struct ServerSecurity {
  std::string zap_domain;  // with CURVE
  std::unique_ptr<zmq::socket_t> monitor;
  std::function<void(const std::string&)> on_refusal;
  std::set<std::string> told;

  ServerSecurity(zmq::socket_t& socket, const CurveServer* curve, std::function<void(const std::string&)> tell)
      : on_refusal(std::move(tell)) {
    if (!curve) return;
    check_key(curve->own.public_key, "the server's public key");
    check_key(curve->own.secret_key, "the server's secret key");
    for (const auto& k : curve->allowed_clients) check_key(k, "an allowed client's key");
    zap_domain = ZapHandler::get().add_domain(curve->allowed_clients);
    socket.set(zmq::sockopt::zap_domain, zap_domain);
    socket.set(zmq::sockopt::curve_server, 1);
    socket.set(zmq::sockopt::curve_secretkey, curve->own.secret_key);
    static std::atomic<int> monitors{0};
    const std::string address = "inproc://splitray-monitor-" + std::to_string(++monitors);
    // Authentication failures are the ZAP handler's to tell; the monitor tells the rest.
    if (zmq_socket_monitor(socket.handle(), address.c_str(),
                           ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL | ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL) == 0) {
      monitor = std::make_unique<zmq::socket_t>(context(), zmq::socket_type::pair);
      monitor->set(zmq::sockopt::linger, 0);
      monitor->connect(address);
    }
  }
  void close(zmq::socket_t& socket) {
    if (!zap_domain.empty()) ZapHandler::get().remove_domain(zap_domain);
    if (monitor) zmq_socket_monitor(socket.handle(), nullptr, 0);
  }
  void refuse(const std::string& why) {
    if (on_refusal && told.insert(why).second) on_refusal(why);
  }
  // Handshake failures (a client without CURVE, or with the wrong server key) and the
  // ZAP handler's refusals.
  void poll_refusals() {
    if (!zap_domain.empty())
      for (const std::string& r : ZapHandler::get().take_refusals(zap_domain)) refuse(r);
    if (!monitor) return;
    for (;;) {
      zmq::message_t event, address;
      if (!monitor->recv(event, zmq::recv_flags::dontwait)) return;
      if (monitor->get(zmq::sockopt::rcvmore)) (void)monitor->recv(address, zmq::recv_flags::dontwait);
      std::uint16_t id = 0;
      if (event.size() >= 2) std::memcpy(&id, event.data(), 2);
      if (id & (ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL | ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL))
        refuse("refused a client that failed the CURVE handshake (no key, or not this server's)");
    }
  }
};

void set_client_curve(zmq::socket_t& socket, const CurveClient* curve) {
  if (!curve) return;
  check_key(curve->server_key, "the server's public key");
  check_key(curve->own.public_key, "the client's public key");
  check_key(curve->own.secret_key, "the client's secret key");
  socket.set(zmq::sockopt::curve_serverkey, curve->server_key);
  socket.set(zmq::sockopt::curve_publickey, curve->own.public_key);
  socket.set(zmq::sockopt::curve_secretkey, curve->own.secret_key);
}

// The socket file an ipc endpoint binds: libzmq leaves it behind when the socket closes,
// so the bound side removes it, if it is still the one it made (a successor may have
// bound the name since). Declared before the socket in a link, so it goes after it.
struct IpcFile {
  std::string path;
  ino_t inode = 0;

  void bound(const std::string& endpoint) {
    if (endpoint.rfind("ipc://", 0) != 0) return;
    struct stat st{};
    if (stat(endpoint.c_str() + 6, &st) != 0) return;
    path = endpoint.substr(6);
    inode = st.st_ino;
  }
  ~IpcFile() {
    struct stat st{};
    if (!path.empty() && stat(path.c_str(), &st) == 0 && st.st_ino == inode) unlink(path.c_str());
  }
};

// ZeroMQ binds an ipc path by unlinking whatever is there: a user's file given by mistake
// would be lost, and a running node's socket silently taken over. Refuse both; a socket
// that nobody listens on (a crashed node's) may be replaced.
void check_ipc_path(const std::string& endpoint) {
  const std::string path = endpoint.substr(6);
  struct stat st{};
  if (lstat(path.c_str(), &st) != 0) return;
  if (!S_ISSOCK(st.st_mode))
    throw Error("cannot listen on " + endpoint + ": " + path + " exists and is not a socket (not replacing it)");
  sockaddr_un addr{};
  if (path.size() >= sizeof addr.sun_path) return;  // ZeroMQ refuses it itself
  addr.sun_family = AF_UNIX;
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return;
  const bool listening = ::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0;
  ::close(fd);
  if (listening) throw Error("cannot listen on " + endpoint + ": another process is listening there");
}

void bind_or_throw(zmq::socket_t& socket, const std::string& endpoint, IpcFile& file) {
  if (endpoint.rfind("tcp://[", 0) == 0 || endpoint.find("::1") != std::string::npos)
    socket.set(zmq::sockopt::ipv6, 1);
  if (endpoint.rfind("ipc://", 0) == 0) check_ipc_path(endpoint);
  try {
    socket.bind(endpoint);
  } catch (const zmq::error_t& err) {
    throw Error("cannot listen on " + endpoint + ": " + err.what());
  }
  file.bound(endpoint);
}

void connect_or_throw(zmq::socket_t& socket, const std::string& endpoint) {
  if (endpoint.rfind("tcp://[", 0) == 0 || endpoint.find("::1") != std::string::npos)
    socket.set(zmq::sockopt::ipv6, 1);
  try {
    socket.connect(endpoint);
  } catch (const zmq::error_t& err) {
    throw Error("cannot connect to " + endpoint + ": " + err.what());
  }
}

}  // namespace

struct RouterLink::Impl {
  IpcFile ipc;
  zmq::socket_t socket{context(), zmq::socket_type::router};
  std::optional<ServerSecurity> security;
};

RouterLink::RouterLink(const std::string& endpoint, bool allow_remote, const CurveServer* curve,
                       std::function<void(const std::string&)> on_refusal)
    : impl_(std::make_unique<Impl>()) {
  check_endpoint(endpoint, allow_remote);
  common_options(impl_->socket);
  impl_->security.emplace(impl_->socket, curve, std::move(on_refusal));
  // An unknown peer is an error to send to, not a silent drop.
  impl_->socket.set(zmq::sockopt::router_mandatory, 1);
  bind_or_throw(impl_->socket, endpoint, impl_->ipc);
}

RouterLink::~RouterLink() { impl_->security->close(impl_->socket); }

std::string RouterLink::endpoint() const { return impl_->socket.get(zmq::sockopt::last_endpoint); }

std::optional<Received> RouterLink::receive(std::chrono::milliseconds wait) {
  impl_->security->poll_refusals();
  auto& s = impl_->socket;
  if (!wait_readable(s, wait)) return std::nullopt;
  for (;;) {
    auto id = recv_part(s);
    if (!id) return std::nullopt;
    if (!s.get(zmq::sockopt::rcvmore)) continue;  // a stray single part: not a peer's message
    auto body = recv_part(s);
    if (!body) return std::nullopt;
    drain_more(s);  // extra parts are not part of the protocol
    return owned(id->to_string(), std::move(*body));
  }
}

bool RouterLink::send(const std::string& peer, std::span<const std::uint8_t> bytes) {
  auto& s = impl_->socket;
  try {
    if (!s.send(zmq::buffer(peer), zmq::send_flags::sndmore | zmq::send_flags::dontwait)) return false;
    return s.send(zmq::buffer(bytes.data(), bytes.size()), zmq::send_flags::dontwait).has_value();
  } catch (const zmq::error_t&) {
    return false;  // EHOSTUNREACH: the peer is gone
  }
}

struct DealerLink::Impl {
  zmq::socket_t socket{context(), zmq::socket_type::dealer};
};

DealerLink::DealerLink(const std::string& endpoint, const CurveClient* curve) : impl_(std::make_unique<Impl>()) {
  check_endpoint(endpoint, true);
  common_options(impl_->socket);
  set_client_curve(impl_->socket, curve);
  // Queue nothing for a peer that is not there: the state is sent whole on (re)connect.
  impl_->socket.set(zmq::sockopt::immediate, 1);
  connect_or_throw(impl_->socket, endpoint);
}

DealerLink::~DealerLink() = default;

std::optional<Received> DealerLink::receive(std::chrono::milliseconds wait) {
  return receive_one(impl_->socket, wait);
}

bool DealerLink::send(std::span<const std::uint8_t> bytes) {
  try {
    return impl_->socket.send(zmq::buffer(bytes.data(), bytes.size()), zmq::send_flags::dontwait).has_value();
  } catch (const zmq::error_t&) {
    return false;
  }
}

struct PublishLink::Impl {
  IpcFile ipc;
  // XPUB: a PUB that also tells of its subscribers.
  zmq::socket_t socket{context(), zmq::socket_type::xpub};
  std::optional<ServerSecurity> security;
  int subscriptions = 0;  // subscribers present: each subscription less each one ended

  void read_subscriptions() {
    while (auto m = recv_part(socket)) {
      if (m->size() == 0) continue;
      const std::uint8_t what = static_cast<const std::uint8_t*>(m->data())[0];
      if (what == 1) ++subscriptions;
      if (what == 0) subscriptions = std::max(subscriptions - 1, 0);
    }
  }
};

PublishLink::PublishLink(const std::string& endpoint, bool allow_remote, const CurveServer* curve,
                         std::function<void(const std::string&)> on_refusal)
    : impl_(std::make_unique<Impl>()) {
  check_endpoint(endpoint, allow_remote);
  common_options(impl_->socket);
  impl_->security.emplace(impl_->socket, curve, std::move(on_refusal));
  // Every subscription and every unsubscription (a subscriber that leaves), not only the
  // first and the last: subscriptions() counts who is there, not who ever joined.
  impl_->socket.set(zmq::sockopt::xpub_verboser, 1);
  bind_or_throw(impl_->socket, endpoint, impl_->ipc);
}

int PublishLink::subscriptions() {
  impl_->security->poll_refusals();
  impl_->read_subscriptions();
  return impl_->subscriptions;
}

PublishLink::~PublishLink() { impl_->security->close(impl_->socket); }

std::string PublishLink::endpoint() const { return impl_->socket.get(zmq::sockopt::last_endpoint); }

void PublishLink::publish(std::span<const std::uint8_t> bytes) {
  impl_->security->poll_refusals();
  impl_->read_subscriptions();
  try {
    (void)impl_->socket.send(zmq::buffer(bytes.data(), bytes.size()), zmq::send_flags::dontwait);
  } catch (const zmq::error_t&) {
    // A PUB socket drops for slow subscribers rather than fail; nothing else can go wrong.
  }
}

struct SubscribeLink::Impl {
  zmq::socket_t socket{context(), zmq::socket_type::sub};
};

SubscribeLink::SubscribeLink(const std::string& endpoint, const CurveClient* curve)
    : impl_(std::make_unique<Impl>()) {
  check_endpoint(endpoint, true);
  common_options(impl_->socket);
  set_client_curve(impl_->socket, curve);
  impl_->socket.set(zmq::sockopt::subscribe, "");
  connect_or_throw(impl_->socket, endpoint);
}

SubscribeLink::~SubscribeLink() = default;

std::optional<Received> SubscribeLink::receive(std::chrono::milliseconds wait) {
  return receive_one(impl_->socket, wait);
}

}  // namespace splitray::protocol
