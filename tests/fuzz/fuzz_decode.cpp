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

#include "protocol/messages.h"
#include "core/scene_builders.h"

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
    const std::size_t n = static_cast<std::size_t>(g.width()) * g.height();
    check(g.pixels() == n && g.consistent());
    std::uint8_t sink = 0;
    for (int i = 0; i < kLayerCount; ++i) sink ^= touch(g.layer_bytes(i));
    // Walk every tree as the update does: it must stay inside its tile's nodes.
    for (std::size_t t = 0; t < g.tiles(); ++t) {
      std::size_t end = g.tile_start[t];
      g.for_each_tree(t, [&](const TreeAt& at) {
        check(at.first == end && at.first < g.tile_start[t + 1]);
        end = g.subtree_end(at.first);
        for (std::size_t i = at.first; i < end; ++i) {
          check(g.object[i] < limits().object_count || g.object[i] == GBuffer::kMiss);
          if (i > at.first) sink ^= touch(g.dir_oct.subspan(i - at.shift, 1));
        }
      });
      check(end == g.tile_start[t + 1]);
    }
    volatile std::uint8_t keep = sink;
    (void)keep;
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
