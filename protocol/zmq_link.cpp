#include "zmq_link.h"

#include <zmq.hpp>

#include "error.h"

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
  std::string host = rest.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  const bool loopback = host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
  if (!loopback && !allow_remote)
    throw Error("endpoint '" + e + "' is not on loopback; binding to another address needs --allow-remote");
}

struct RouterLink::Impl {
  zmq::socket_t socket{context(), zmq::socket_type::router};
};

RouterLink::RouterLink(const std::string& endpoint, bool allow_remote) : impl_(std::make_unique<Impl>()) {
  check_endpoint(endpoint, allow_remote);
  common_options(impl_->socket);
  // An unknown peer is an error to send to, not a silent drop.
  impl_->socket.set(zmq::sockopt::router_mandatory, 1);
  if (endpoint.rfind("tcp://[", 0) == 0 || endpoint.find("::1") != std::string::npos)
    impl_->socket.set(zmq::sockopt::ipv6, 1);
  try {
    impl_->socket.bind(endpoint);
  } catch (const zmq::error_t& err) {
    throw Error("cannot listen on " + endpoint + ": " + err.what());
  }
}

RouterLink::~RouterLink() = default;

std::optional<Received> RouterLink::receive(std::chrono::milliseconds wait) {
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

DealerLink::DealerLink(const std::string& endpoint) : impl_(std::make_unique<Impl>()) {
  check_endpoint(endpoint, true);
  common_options(impl_->socket);
  // Queue nothing for a peer that is not there: the state is sent whole on (re)connect.
  impl_->socket.set(zmq::sockopt::immediate, 1);
  if (endpoint.rfind("tcp://[", 0) == 0 || endpoint.find("::1") != std::string::npos)
    impl_->socket.set(zmq::sockopt::ipv6, 1);
  try {
    impl_->socket.connect(endpoint);
  } catch (const zmq::error_t& err) {
    throw Error("cannot connect to " + endpoint + ": " + err.what());
  }
}

DealerLink::~DealerLink() = default;

std::optional<Received> DealerLink::receive(std::chrono::milliseconds wait) {
  auto& s = impl_->socket;
  if (!wait_readable(s, wait)) return std::nullopt;
  auto body = recv_part(s);
  if (!body) return std::nullopt;
  drain_more(s);
  return owned({}, std::move(*body));
}

bool DealerLink::send(std::span<const std::uint8_t> bytes) {
  try {
    return impl_->socket.send(zmq::buffer(bytes.data(), bytes.size()), zmq::send_flags::dontwait).has_value();
  } catch (const zmq::error_t&) {
    return false;
  }
}

}  // namespace splitray::protocol
