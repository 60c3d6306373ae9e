#include "interact_node/memory_budget.h"

#include <unistd.h>

#include "core/error.h"
#include "core/gbuffer.h"

namespace splitray {

namespace {

// The process before any image: the scene, Embree's BVH, the libraries (the demo: ~15 MiB).
constexpr std::size_t kBaseBytes = std::size_t{64} << 20;
// The final image (12 B/px), its 8-bit copy and encoding for PNG (3 + ~1 B/px).
constexpr std::size_t kImageBytesPerPixel = 16;

std::string mib(std::size_t bytes) { return std::to_string((bytes + (1u << 20) - 1) >> 20) + " MiB"; }

}  // namespace

std::size_t estimate_render_bytes(int width, int height, int depth, bool split) {
  const std::size_t pixels = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  const std::size_t per_pixel = kImageBytesPerPixel + (split ? gbuffer_bytes_per_pixel(depth) + 1 : 0);
  return kBaseBytes + pixels * per_pixel;
}

std::size_t default_memory_bound() {
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
  if (pages <= 0 || page <= 0) return std::size_t{8} << 30;
  return static_cast<std::size_t>(pages) * static_cast<std::size_t>(page) / 2;
}

void check_render_memory(int width, int height, int depth, bool split, std::size_t max_mib) {
  const std::size_t bound = max_mib > 0 ? max_mib << 20 : default_memory_bound();
  const std::size_t need = estimate_render_bytes(width, height, depth, split);
  if (need <= bound) return;
  throw Error(std::to_string(width) + "x" + std::to_string(height) + " at depth " + std::to_string(depth) +
              (split ? " (split)" : " (full)") + " needs about " + mib(need) + " of memory, more than the " +
              mib(bound) +
              (max_mib > 0 ? " that --max-memory allows" : " bound (half of this host's memory; --max-memory MIB sets another)"));
}

}  // namespace splitray
