#include "interact_node/stop_signal.h"

#include <atomic>
#include <csignal>

namespace splitray {

namespace {

std::atomic<int> g_signal{0};
static_assert(std::atomic<int>::is_always_lock_free, "set from a signal handler");

void on_signal(int sig) { g_signal.store(sig); }

}  // namespace

void stop_on_signals() {
  g_signal.store(0);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
}

bool stop_requested() { return g_signal.load() != 0; }

const char* stop_signal_name() { return g_signal.load() == SIGINT ? "SIGINT" : "SIGTERM"; }

}  // namespace splitray
