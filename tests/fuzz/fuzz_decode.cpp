// protocol::decode(), the one place where a peer's bytes become values: it returns or
// throws DecodeError, nothing else, and what it returns can be indexed without further
// checks (messages.h). Each input is decoded twice: copied (as from a socket) and in place
// (as from the shared-memory ring), the two ways a frame's layers are placed.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <variant>
#include <vector>

#include "messages.h"
#include "scene_builders.h"

namespace {

using namespace splitray;
using namespace splitray::protocol;

const Limits& limits() {
  static const Limits l = [] {
    Limits out = limits_for(demo_scene());
    // Small enough that an input claiming huge layers is refused before it costs memory.
    out.max_width = out.max_height = 2048;
    out.max_raw_bytes = std::size_t{64} << 20;
    return out;
  }();
  return l;
}

void check(bool ok) {
  if (!ok) std::abort();  // a decoded message that breaks what decode() promises
}

// Reads every element a renderer may read, so that a layer shorter than it claims is a
// read out of bounds.
template <class T>
std::uint8_t touch(std::span<const T> s) {
  std::uint8_t x = 0;
  for (const T& v : s) {
    std::uint8_t b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    for (std::uint8_t c : b) x ^= c;
  }
  return x;
}

void check_message(const Message& m) {
  if (const auto* v = std::get_if<ViewStateMsg>(&m)) {
    check(v->transforms.size() == limits().object_count && v->views.size() <= kMaxViews);
    for (std::size_t i = 0; i < v->selection.size(); ++i)
      check(v->selection[i] < limits().object_count && (i == 0 || v->selection[i - 1] < v->selection[i]));
  } else if (const auto* f = std::get_if<FrameMsg>(&m)) {
    check(f->gbuffer != nullptr);
    const GBuffer& g = *f->gbuffer;
    const std::size_t n = static_cast<std::size_t>(g.width()) * g.height(), nodes = g.nodes;
    check(g.pixels() == n && g.primary_t.size() == n && g.object.size() == n * nodes &&
          g.visible.size() == n * nodes && g.dir_oct.size() == n * (nodes - 1) &&
          g.t_half.size() == n * (nodes - 1) && g.tile_beams.size() == g.tiles() * g.beams_per_tile());
    volatile std::uint8_t sink = touch(g.radiance) ^ touch(g.primary_t) ^ touch(g.object) ^ touch(g.visible) ^
                                 touch(g.dir_oct) ^ touch(g.t_half) ^ touch(g.tile_beams);
    (void)sink;
    for (std::size_t i = 0; i < g.object.size(); ++i)
      check(g.object[i] < limits().object_count || g.object[i] == GBuffer::kMiss ||
            g.object[i] == GBuffer::kUntraced);
  }
}

void decode_one(std::span<const std::uint8_t> bytes, std::shared_ptr<const void> keep_alive) {
  try {
    check_message(decode(bytes, limits(), std::move(keep_alive)));
  } catch (const DecodeError&) {
    // A clean refusal. Any other exception escapes and is reported as a crash.
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  decode_one({data, size}, nullptr);
  // In place: bytes that a shared pointer owns, aligned as a transport's buffer is.
  auto owned = std::make_shared<std::vector<std::max_align_t>>((size + sizeof(std::max_align_t) - 1) /
                                                               sizeof(std::max_align_t));
  if (size) std::memcpy(owned->data(), data, size);
  decode_one({reinterpret_cast<const std::uint8_t*>(owned->data()), size}, owned);
  return 0;
}
