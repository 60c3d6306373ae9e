// delay_proxy: a TCP proxy that holds every byte for a fixed time in each direction, and
// optionally limits the rate, to simulate a link with latency where the kernel has no
// netem. Bounded: it exits after --max-seconds. Used by the integration tests and the
// link benchmark; loopback only. Signals cut the link for the chaos test: SIGUSR1 stalls
// it (a partition: nothing moves, new connections wait), SIGUSR2 restores it, SIGHUP
// resets it (every connection closed at once).
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <deque>
#include <iostream>
#include <string>
#include <vector>

namespace {

using Clock = std::chrono::steady_clock;

// Set by the signals, read by the loop (poll() wakes at least every millisecond).
volatile std::sig_atomic_t g_stalled = 0;
volatile std::sig_atomic_t g_reset = 0;

void on_stall(int) { g_stalled = 1; }
void on_restore(int) { g_stalled = 0; }
void on_reset(int) { g_reset = 1; }

struct Chunk {
  Clock::time_point due;
  std::vector<char> bytes;
  std::size_t sent = 0;
};

// One direction of one connection.
struct Pipe {
  int from = -1, to = -1;
  std::deque<Chunk> queue;
  bool from_closed = false;
  double budget = 0.0;  // bytes that may go now (rate limit)
};

struct Conn {
  Pipe up, down;
};

int listen_on(int port) {
  int s = socket(AF_INET, SOCK_STREAM, 0);
  int one = 1;
  setsockopt(s, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || listen(s, 16) != 0) {
    std::perror("delay_proxy: listen");
    std::exit(1);
  }
  fcntl(s, F_SETFL, O_NONBLOCK);
  return s;
}

int connect_to(const std::string& host, int port) {
  int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  if (inet_pton(AF_INET, host.c_str(), &a.sin_addr) != 1) {
    std::cerr << "delay_proxy: '" << host << "' is not an IPv4 address\n";
    std::exit(1);
  }
  if (connect(s, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(s);
    return -1;
  }
  int one = 1;
  setsockopt(s, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  fcntl(s, F_SETFL, O_NONBLOCK);
  return s;
}

const char* kUsage = R"(usage: delay_proxy --listen PORT --to [HOST:]PORT [--delay-ms D] [--rate-mbps R] [--max-seconds S]
Forwards TCP connections from 127.0.0.1:PORT to HOST:TO (default 127.0.0.1; a test's own
host in a network namespace, never anything else), delaying every byte by D
ms each way (default 50) and limiting each direction to R megabits/s (default: none).
Exits after S seconds (default 600).
Signals: SIGUSR1 stalls the link (bytes wait, new connections wait in the backlog),
SIGUSR2 restores it, SIGHUP closes every connection (later ones are forwarded again).
)";

}  // namespace

int main(int argc, char** argv) {
  int listen_port = 0, to_port = 0;
  std::string to_host = "127.0.0.1";
  double delay_ms = 50.0, rate_mbps = 0.0, max_seconds = 600.0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::cerr << "delay_proxy: " << a << " needs a value\n";
        std::exit(1);
      }
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      std::cout << kUsage;
      return 0;
    } else if (a == "--listen") {
      listen_port = std::stoi(next());
    } else if (a == "--to") {
      const std::string to = next();
      const auto colon = to.rfind(':');
      if (colon != std::string::npos) to_host = to.substr(0, colon);
      to_port = std::stoi(colon == std::string::npos ? to : to.substr(colon + 1));
    } else if (a == "--delay-ms") {
      delay_ms = std::stod(next());
    } else if (a == "--rate-mbps") {
      rate_mbps = std::stod(next());
    } else if (a == "--max-seconds") {
      max_seconds = std::stod(next());
    } else {
      std::cerr << "delay_proxy: unknown option '" << a << "' (see --help)\n";
      return 1;
    }
  }
  if (listen_port <= 0 || to_port <= 0) {
    std::cerr << "delay_proxy: --listen and --to are required\n";
    return 1;
  }
  signal(SIGPIPE, SIG_IGN);
  signal(SIGUSR1, on_stall);
  signal(SIGUSR2, on_restore);
  signal(SIGHUP, on_reset);
  const int server = listen_on(listen_port);
  const auto delay = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double, std::milli>(delay_ms));
  const double bytes_per_s = rate_mbps * 1e6 / 8.0;
  const auto end = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(max_seconds));
  std::vector<Conn> conns;
  auto last = Clock::now();
  std::vector<char> buf(1 << 16);
  while (Clock::now() < end) {
    if (g_reset) {
      g_reset = 0;
      for (auto& c : conns) {
        close(c.up.from);
        close(c.down.from);
      }
      conns.clear();
    }
    // Stalled, nothing is read, accepted or written: what was sent waits in the kernel.
    if (g_stalled) {
      poll(nullptr, 0, 1);
      last = Clock::now();
      continue;
    }
    std::vector<pollfd> fds{{server, POLLIN, 0}};
    for (auto& c : conns) {
      fds.push_back({c.up.from, static_cast<short>(c.up.from_closed ? 0 : POLLIN), 0});
      fds.push_back({c.down.from, static_cast<short>(c.down.from_closed ? 0 : POLLIN), 0});
    }
    poll(fds.data(), fds.size(), 1);
    const auto now = Clock::now();
    const double dt = std::chrono::duration<double>(now - last).count();
    last = now;
    if (fds[0].revents & POLLIN) {
      int client = accept(server, nullptr, nullptr);
      if (client >= 0) {
        int upstream = connect_to(to_host, to_port);
        if (upstream < 0) {
          close(client);
        } else {
          int one = 1;
          setsockopt(client, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
          fcntl(client, F_SETFL, O_NONBLOCK);
          Conn c;
          c.up.from = client, c.up.to = upstream;
          c.down.from = upstream, c.down.to = client;
          conns.push_back(std::move(c));
        }
      }
    }
    for (auto& c : conns)
      for (Pipe* p : {&c.up, &c.down}) {
        if (!p->from_closed) {
          for (;;) {
            const ssize_t n = read(p->from, buf.data(), buf.size());
            if (n > 0) {
              p->queue.push_back({now + delay, std::vector<char>(buf.begin(), buf.begin() + n), 0});
            } else {
              if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK)) p->from_closed = true;
              break;
            }
          }
        }
        if (bytes_per_s > 0.0) p->budget = std::min(p->budget + dt * bytes_per_s, bytes_per_s * 0.01 + 65536.0);
        while (!p->queue.empty() && p->queue.front().due <= now) {
          Chunk& ch = p->queue.front();
          std::size_t want = ch.bytes.size() - ch.sent;
          if (bytes_per_s > 0.0) want = std::min<std::size_t>(want, static_cast<std::size_t>(std::max(0.0, p->budget)));
          if (want == 0) break;
          const ssize_t n = write(p->to, ch.bytes.data() + ch.sent, want);
          if (n <= 0) break;
          ch.sent += static_cast<std::size_t>(n);
          if (bytes_per_s > 0.0) p->budget -= static_cast<double>(n);
          if (ch.sent == ch.bytes.size()) p->queue.pop_front();
        }
      }
    // A connection ends when either side closed and what it sent has gone out.
    for (auto it = conns.begin(); it != conns.end();) {
      const bool done = (it->up.from_closed && it->up.queue.empty()) || (it->down.from_closed && it->down.queue.empty());
      if (done) {
        close(it->up.from);
        close(it->down.from);
        it = conns.erase(it);
      } else {
        ++it;
      }
    }
  }
  return 0;
}
