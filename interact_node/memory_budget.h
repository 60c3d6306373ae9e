// What a render of a given size will take in memory, estimated before any work, and the
// bound it must stay under: an image too big for the host is refused in one line at
// start instead of swapping for minutes or being killed half-way.
#pragma once

#include <cstddef>
#include <string>

namespace splitray {

// Bytes a session of width x height at `depth` takes at its peak, about (measured: the
// G-buffers' layers in split mode, the images, the output's encoding; within 10% of the
// peak resident set from 1024x1024 to 2048x2048, depths 1 and 4).
std::size_t estimate_render_bytes(int width, int height, int depth, bool split);

// The default bound: half of this host's physical memory.
std::size_t default_memory_bound();

// Throws Error naming the estimate and the bound if the render would not fit under
// `max_mib` MiB (0: default_memory_bound()).
void check_render_memory(int width, int height, int depth, bool split, std::size_t max_mib);

}  // namespace splitray
