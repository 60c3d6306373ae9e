// What interact_node does, as a library so that tests can drive it in-process too.
#pragma once

#include <iosfwd>

#include "interact_node/options.h"

namespace splitray {

// Runs the node; returns the process exit code. Errors are thrown as splitray::Error.
int run_interact(const InteractOptions& options, std::ostream& out);

}  // namespace splitray
