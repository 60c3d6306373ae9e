// The precompute service: follows the view state that interact nodes send, precomputes
// R's G-buffers for the newest state at its own (navigation) rate, and streams them:
// over the ZeroMQ link under credit-based flow control, or into a shared-memory ring.
// It never waits for an interact node: a slow one gets fewer, newer frames.
#pragma once

#include <atomic>
#include <iosfwd>

#include "precompute_node/options.h"

namespace splitray {

// Runs until `stop` becomes true. Logs one line per event worth knowing to `log`.
void run_precompute(const PrecomputeOptions& options, const std::atomic<bool>& stop, std::ostream& log);

}  // namespace splitray
