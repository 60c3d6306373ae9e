// SIGINT and SIGTERM (what Ctrl-C, the launcher and systemd send) as a request to stop at
// the next safe point, a frame boundary, so that what was done is written whole.
#pragma once

namespace splitray {

// Installs the handlers and clears an earlier request.
void stop_on_signals();
bool stop_requested();
// "SIGTERM" or "SIGINT": the signal that asked, once stop_requested().
const char* stop_signal_name();

}  // namespace splitray
