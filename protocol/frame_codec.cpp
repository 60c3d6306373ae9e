// The frame codec: a G-buffer's layers (gbuffer_layout.h's table) and a pass's radiance
// on the wire, each layer compressed on its own; and their checked decoding.
#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <mutex>
#include <optional>

#include <lz4.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <zstd.h>

#include "core/camera.h"
#include "core/tiling.h"
#include "protocol/codec_detail.h"
#include "protocol/messages.h"

namespace splitray::protocol {

using namespace detail;

namespace {

// ---- The layers of a frame (gbuffer_layout.h's table) ----

constexpr wire::Encoding encoding_of(Element e) {
  switch (e) {
    case Element::F32:
    case Element::Beam:  // a beam is its 19 floats
      return wire::Encoding::F32;
    case Element::F32x3:
      return wire::Encoding::F32x3;
    case Element::U8:
      return wire::Encoding::U8;
    case Element::U16:
      return wire::Encoding::U16;
    case Element::U32:
      return wire::Encoding::U32;
  }
  return wire::Encoding::F32;
}

constexpr std::size_t kBeamFloats = element_bytes(Element::Beam) / sizeof(float);

template <class T>
std::span<const std::uint8_t> as_bytes_of(std::span<const T> s) {
  return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size_bytes()};
}

// ---- Compression ----

struct Packed {
  wire::Compression compression = wire::Compression::None;
  std::span<const std::uint8_t> raw;
  std::size_t lane = 1;        // the scalars' width: lanes the bytes are shuffled in first
  std::uint8_t shuffle = 0;    // the lanes they were shuffled in (0: not)
  Layer<std::uint8_t> packed;  // the compressed bytes, unless None

  std::span<const std::uint8_t> bytes() const {
    return compression == wire::Compression::None ? raw : std::span<const std::uint8_t>(packed);
  }
};

// Byte shuffling (as in Blosc): the k-byte scalars' bytes in k lanes, first bytes first. A
// float's sign and exponent bytes then lie together and repeat, which the compressors
// find: the demo's G-buffer takes 6.1 B/px with lz4 at depth 1, against 10.9 unshuffled.
template <std::size_t L>
void shuffle_lanes(const std::uint8_t* in, std::size_t m, std::uint8_t* out) {
  for (std::size_t k = 0; k < m; ++k)
    for (std::size_t b = 0; b < L; ++b) out[b * m + k] = in[k * L + b];
}

template <std::size_t L>
void unshuffle_lanes(const std::uint8_t* in, std::size_t m, std::uint8_t* out) {
  for (std::size_t k = 0; k < m; ++k)
    for (std::size_t b = 0; b < L; ++b) out[k * L + b] = in[b * m + k];
}

void shuffle_bytes(std::span<const std::uint8_t> in, std::size_t lane, std::uint8_t* out) {
  const std::size_t m = in.size() / lane;
  if (lane == 4) return shuffle_lanes<4>(in.data(), m, out);
  if (lane == 2) return shuffle_lanes<2>(in.data(), m, out);
  std::memcpy(out, in.data(), in.size());
}

void unshuffle_bytes(std::span<const std::uint8_t> in, std::size_t lane, std::uint8_t* out) {
  const std::size_t m = in.size() / lane;
  if (lane == 4) return unshuffle_lanes<4>(in.data(), m, out);
  if (lane == 2) return unshuffle_lanes<2>(in.data(), m, out);
  std::memcpy(out, in.data(), in.size());
}

// Memory that shuffled bytes pass through, recycled frame to frame (fresh pages cost as
// much as the shuffle): a buffer is taken for one layer and given back, so the pool holds
// about what one frame's layers take at once.
class Staging {
 public:
  explicit Staging(std::size_t n) {
    {
      const std::lock_guard<std::mutex> lock(mutex());
      if (!pool().empty()) {
        buffer_ = std::move(pool().back());
        pool().pop_back();
      }
    }
    if (buffer_.size() < n) buffer_.resize(n);
    bytes_ = {buffer_.data(), n};
  }
  ~Staging() {
    const std::lock_guard<std::mutex> lock(mutex());
    pool().push_back(std::move(buffer_));
  }
  Staging(const Staging&) = delete;
  Staging& operator=(const Staging&) = delete;
  std::span<std::uint8_t> bytes() const { return bytes_; }

 private:
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  static std::vector<Layer<std::uint8_t>>& pool() {
    static std::vector<Layer<std::uint8_t>> p;
    return p;
  }
  Layer<std::uint8_t> buffer_;
  std::span<std::uint8_t> bytes_;
};

// Compresses `p.raw`, shuffled in its scalars' lanes; leaves it uncompressed where the
// compressor cannot take it or it would not shrink (random-looking floats), which also
// spares the receiver the work.
void pack(Packed& p, Compression compression) {
  const std::size_t n = p.raw.size();
  p.shuffle = 0;
  std::span<const std::uint8_t> from = p.raw;
  std::optional<Staging> shuffled;
  if (compression != Compression::None && p.lane > 1 && n % p.lane == 0) {
    shuffled.emplace(n);
    shuffle_bytes(p.raw, p.lane, shuffled->bytes().data());
    from = shuffled->bytes();
  }
  if (compression == Compression::Lz4 && n > 0 && n <= static_cast<std::size_t>(LZ4_MAX_INPUT_SIZE)) {
    const int bound = LZ4_compressBound(static_cast<int>(n));
    p.packed.resize(static_cast<std::size_t>(bound));
    const int size =
        LZ4_compress_default(reinterpret_cast<const char*>(from.data()),
                             reinterpret_cast<char*>(p.packed.data()), static_cast<int>(n), bound);
    if (size > 0 && static_cast<std::size_t>(size) < n) {
      p.packed.resize(static_cast<std::size_t>(size));
      p.compression = wire::Compression::Lz4;
      p.shuffle = from.data() == p.raw.data() ? 0 : static_cast<std::uint8_t>(p.lane);
      return;
    }
  } else if (compression == Compression::Zstd && n > 0) {
    const std::size_t bound = ZSTD_compressBound(n);
    p.packed.resize(bound);
    // Level 1: the fastest of the regular levels; a frame is waited for.
    const std::size_t size = ZSTD_compress(p.packed.data(), bound, from.data(), n, 1);
    if (!ZSTD_isError(size) && size < n) {
      p.packed.resize(size);
      p.compression = wire::Compression::Zstd;
      p.shuffle = from.data() == p.raw.data() ? 0 : static_cast<std::uint8_t>(p.lane);
      return;
    }
  }
  p.packed = {};
  p.compression = wire::Compression::None;
}

void decompress(const char* name, wire::Compression compression, std::span<const std::uint8_t> data,
                std::span<std::uint8_t> raw);

// Decompresses (or copies) a layer's data into exactly raw.size() bytes, and puts shuffled
// bytes back in order (`shuffle`: the lanes, 0 for none; checked by the caller).
void unpack(const char* name, wire::Compression compression, std::uint8_t shuffle, std::span<const std::uint8_t> data,
            std::span<std::uint8_t> raw) {
  if (shuffle <= 1) return decompress(name, compression, data, raw);
  const Staging staging(raw.size());
  decompress(name, compression, data, staging.bytes());
  unshuffle_bytes(staging.bytes(), shuffle, raw.data());
}

// Decompresses (or copies) a layer's data into exactly raw.size() bytes.
void decompress(const char* name, wire::Compression compression, std::span<const std::uint8_t> data,
                std::span<std::uint8_t> raw) {
  const std::size_t n = raw.size();
  std::uint8_t dummy;
  std::uint8_t* out = n > 0 ? raw.data() : &dummy;  // the codecs want a real pointer
  switch (compression) {
    case wire::Compression::None:
      if (data.size() != n)
        fail(Kind::Inconsistent, std::string("layer '") + name + "' holds " + std::to_string(data.size()) +
                                     " bytes, its raw_bytes says " + std::to_string(n));
      if (n > 0) std::memcpy(out, data.data(), n);
      return;
    case wire::Compression::Lz4: {
      if (n > static_cast<std::size_t>(LZ4_MAX_INPUT_SIZE) ||
          data.size() > static_cast<std::size_t>(INT32_MAX))
        fail(Kind::Oversized, std::string("layer '") + name + "' is too large for one lz4 block");
      const int size =
          LZ4_decompress_safe(reinterpret_cast<const char*>(data.data()), reinterpret_cast<char*>(out),
                              static_cast<int>(data.size()), static_cast<int>(n));
      if (size < 0) fail(Kind::Malformed, std::string("layer '") + name + "': corrupt lz4 data");
      if (static_cast<std::size_t>(size) != n)
        fail(Kind::Inconsistent, std::string("layer '") + name + "': lz4 data decompresses to " +
                                     std::to_string(size) + " bytes, its raw_bytes says " +
                                     std::to_string(n));
      return;
    }
    case wire::Compression::Zstd: {
      const unsigned long long content = ZSTD_getFrameContentSize(data.data(), data.size());
      if (content == ZSTD_CONTENTSIZE_ERROR)
        fail(Kind::Malformed, std::string("layer '") + name + "': not a zstd frame");
      if (content == ZSTD_CONTENTSIZE_UNKNOWN)
        fail(Kind::Malformed, std::string("layer '") + name + "': zstd frame without its content size");
      if (content != n)
        fail(Kind::Inconsistent, std::string("layer '") + name + "': zstd data decompresses to " +
                                     std::to_string(content) + " bytes, its raw_bytes says " +
                                     std::to_string(n));
      // Capacity n: a stream that would write more (a second frame) fails here.
      const std::size_t size = ZSTD_decompress(out, n, data.data(), data.size());
      if (ZSTD_isError(size))
        fail(Kind::Malformed,
             std::string("layer '") + name + "': corrupt zstd data (" + ZSTD_getErrorName(size) + ")");
      if (size != n)
        fail(Kind::Inconsistent, std::string("layer '") + name + "': zstd data decompresses to " +
                                     std::to_string(size) + " bytes, its raw_bytes says " +
                                     std::to_string(n));
      return;
    }
  }
  fail(Kind::Malformed, std::string("layer '") + name + "': unknown compression " +
                            std::to_string(static_cast<int>(compression)));
}

// Lets a frame's builder write into the vector that encode_frame returns: a fresh buffer
// of a frame's size costs its page faults, as much as compressing it, so there is one.
class VectorAllocator : public fb::Allocator {
 public:
  VectorAllocator() = default;
  // `spare`, an earlier message's buffer, serves the first allocation it is big enough
  // for: its pages are already mapped (fresh ones cost more than the encoding).
  explicit VectorAllocator(std::vector<std::uint8_t> spare) : spare_(std::move(spare)) {}
  std::uint8_t* allocate(std::size_t size) override {
    if (spare_.capacity() >= size) {
      spare_.resize(std::max(spare_.size(), size));
      return buffers_.emplace_back(std::move(spare_)).data();
    }
    return buffers_.emplace_back(size).data();
  }
  void deallocate(std::uint8_t* p, std::size_t) override {
    std::erase_if(buffers_, [p](const std::vector<std::uint8_t>& b) { return b.data() == p; });
  }
  // The buffer holding [data, data + size), moved out with those bytes at its front.
  std::vector<std::uint8_t> take(const std::uint8_t* data, std::size_t size) {
    for (auto it = buffers_.begin(); it != buffers_.end(); ++it)
      if (data >= it->data() && data + size <= it->data() + it->size()) {
        std::vector<std::uint8_t> out = std::move(*it);
        buffers_.erase(it);
        std::memmove(out.data(), data, size);
        out.resize(size);
        return out;
      }
    return {data, data + size};
  }

 private:
  std::vector<std::vector<std::uint8_t>> buffers_;
  std::vector<std::uint8_t> spare_;
};

struct LayerIn {
  const wire::Layer* layer = nullptr;
  std::span<const std::uint8_t> data;
  std::size_t raw = 0;
  std::uint8_t* dst = nullptr;  // where to unpack it; null: read in place
};

// Points `span` at the layer's bytes in the message, or at `storage` sized for them.
template <class T, class Storage>
void place(LayerIn& in, std::span<const T>& span, Storage& storage, bool in_place) {
  const std::size_t count = in.raw / sizeof(T);
  if (in_place && in.layer->compression() == wire::Compression::None &&
      reinterpret_cast<std::uintptr_t>(in.data.data()) % alignof(T) == 0) {
    span = {reinterpret_cast<const T*>(in.data.data()), count};
    return;
  }
  storage.resize(count);
  in.dst = reinterpret_cast<std::uint8_t*>(storage.data());
  span = storage;
}

}  // namespace

// A layer's shuffle is none, or its scalars' width where it is compressed.
void check_shuffle(const std::string& what, const wire::Layer& layer, Element element) {
  const std::uint8_t k = layer.shuffle();
  if (k == 0) return;
  if (k != scalar_bytes(element) || k == 1 || layer.compression() == wire::Compression::None ||
      layer.raw_bytes() % k != 0)
    fail(Kind::Inconsistent, what + " is shuffled in lanes of " + std::to_string(k) + " bytes, which its " +
                                 (layer.compression() == wire::Compression::None ? "uncompressed data"
                                                                                  : "encoding") +
                                 " does not allow");
}

namespace detail {

PassMsg decode_pass(const wire::Pass& p, const Limits& limits) {
  check_size(p.width(), p.height(), limits, "pass");
  const wire::Layer* layer = p.radiance();
  if (!layer || !layer->name() || layer->name()->str() != "radiance" || layer->encoding() != wire::Encoding::F32x3)
    fail(Kind::Inconsistent, "pass without its F32x3 layer 'radiance'");
  const std::size_t pixels = std::size_t{p.width()} * p.height();
  if (layer->raw_bytes() != pixels * sizeof(glm::vec3))
    fail(Kind::Inconsistent, "pass layer 'radiance' of " + std::to_string(layer->raw_bytes()) + " bytes for " +
                                 std::to_string(p.width()) + "x" + std::to_string(p.height()) + " pixels");
  if (layer->raw_bytes() > limits.max_raw_bytes) fail(Kind::Oversized, "pass layer 'radiance' is too large");
  PassMsg out{p.rest_serial(), p.view_id(), p.sample(), p.compute_ms(), p.sent_ns(),
              Image(static_cast<int>(p.width()), static_cast<int>(p.height()))};
  const std::span<const std::uint8_t> data =
      layer->data() ? std::span<const std::uint8_t>(layer->data()->data(), layer->data()->size())
                    : std::span<const std::uint8_t>();
  check_shuffle("pass layer 'radiance'", *layer, Element::F32x3);
  unpack("radiance", layer->compression(), layer->shuffle(), data,
         {reinterpret_cast<std::uint8_t*>(out.radiance.pixels().data()), pixels * sizeof(glm::vec3)});
  for (const glm::vec3& v : out.radiance.pixels())
    if (!std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z))
      fail(Kind::Inconsistent, "pass radiance is NaN or infinite");
  return out;
}

FrameMsg decode_frame(const wire::Frame& f, const Limits& limits, std::shared_ptr<const void> keep_alive,
                      std::shared_ptr<GBufferLayers> recycle) {
  const std::string what = "frame of view " + std::to_string(f.view_id());
  if (!f.camera()) fail(Kind::Malformed, what + " has no camera");
  const Camera camera = from_wire(*f.camera());
  if (const std::string p = camera_problem(camera); !p.empty())
    fail(Kind::Inconsistent, what + "'s camera " + p);
  check_size(f.width(), f.height(), limits, what);
  if (f.depth() > static_cast<std::uint32_t>(kMaxDepth))
    fail(Kind::Inconsistent,
         what + ": depth " + std::to_string(f.depth()) + " exceeds " + std::to_string(kMaxDepth));
  const int depth = static_cast<int>(f.depth());
  if (f.light_count() > static_cast<std::uint32_t>(kMaxLights) || limits.light_count < 0 ||
      f.light_count() != static_cast<std::uint32_t>(limits.light_count))
    fail(Kind::Inconsistent, what + " for " + std::to_string(f.light_count()) + " lights, the scene has " +
                                 std::to_string(limits.light_count));
  const int width = static_cast<int>(f.width()), height = static_cast<int>(f.height());
  const std::size_t pixels = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  // Every pixel has its primary node, and none has more than a full tree.
  if (f.nodes() < pixels || f.nodes() > pixels * static_cast<std::size_t>(node_count(depth)))
    fail(Kind::Inconsistent, what + ": " + std::to_string(f.nodes()) + " nodes for " + std::to_string(pixels) +
                                 " pixels at depth " + std::to_string(depth));
  const LayerShape shape{pixels, f.nodes(), tile_count(width, height), f.light_count()};

  // Every layer exactly once, of its encoding and size.
  std::array<LayerIn, kLayerCount> in;
  if (!f.layers()) fail(Kind::Malformed, what + " has no layers");
  for (const wire::Layer* layer : *f.layers()) {
    if (!layer->name()) fail(Kind::Malformed, what + " has a layer without a name");
    const std::string name = layer->name()->str();
    int index = 0;
    while (index < kLayerCount && name != kGBufferLayers[index].name) ++index;
    if (index == kLayerCount) fail(Kind::Inconsistent, what + " has an unknown layer '" + name + "'");
    if (in[index].layer) fail(Kind::Inconsistent, what + " has layer '" + name + "' twice");
    const wire::Encoding encoding = encoding_of(kGBufferLayers[index].element);
    if (layer->encoding() != encoding)
      fail(Kind::Inconsistent, what + ": layer '" + name + "' has encoding " +
                                   std::to_string(static_cast<int>(layer->encoding())) + ", expected " +
                                   wire::EnumNameEncoding(encoding));
    if (layer->compression() > wire::Compression::MAX)
      fail(Kind::Malformed, what + ": layer '" + name + "' has unknown compression " +
                                std::to_string(static_cast<int>(layer->compression())));
    check_shuffle(what + ": layer '" + name + "'", *layer, kGBufferLayers[index].element);
    const std::size_t expected = shape.bytes(index);
    if (layer->raw_bytes() != expected)
      fail(Kind::Inconsistent, what + ": layer '" + name + "' has raw_bytes " +
                                   std::to_string(layer->raw_bytes()) + ", expected " +
                                   std::to_string(expected) + " for " + std::to_string(width) + "x" +
                                   std::to_string(height) + " depth " + std::to_string(depth));
    in[index].layer = layer;
    if (layer->data()) in[index].data = {layer->data()->data(), layer->data()->size()};
    in[index].raw = expected;
    if (layer->compression() == wire::Compression::None && in[index].data.size() != expected)
      fail(Kind::Inconsistent, what + ": layer '" + name + "' holds " +
                                   std::to_string(in[index].data.size()) + " bytes, its raw_bytes says " +
                                   std::to_string(expected));
  }
  std::size_t total = 0;
  for (int i = 0; i < kLayerCount; ++i) {
    if (!in[i].layer) fail(Kind::Inconsistent, what + " lacks layer '" + kGBufferLayers[i].name + "'");
    total += in[i].raw;
  }
  if (total > limits.max_raw_bytes)
    fail(Kind::Oversized, what + " takes " + std::to_string(total) + " bytes decompressed, at most " +
                              std::to_string(limits.max_raw_bytes));

  auto g = std::make_shared<GBuffer>();
  g->state.camera = camera;
  g->state.width = width;
  g->state.height = height;
  g->state.depth = depth;
  g->tiles_x = tiles_along(width);
  g->tiles_y = tiles_along(height);
  g->layers = recycle ? std::move(recycle) : std::make_shared<GBufferLayers>();
  const bool in_place = keep_alive != nullptr;
  visit_layers(*g, *g->layers, [&](int layer, auto& view, auto& storage) { place(in[layer], view, storage, in_place); });
  g->light_count = static_cast<int>(shape.lights);
  bool any_in_place = false;
  for (const LayerIn& l : in) any_in_place = any_in_place || !l.dst;
  if (any_in_place) g->external = std::move(keep_alive);
  bool any_owned = false;
  for (const LayerIn& l : in) any_owned = any_owned || l.dst;
  if (!any_owned) g->layers.reset();

  // The big layers are independent: decompress them side by side.
  tbb::parallel_for(0, static_cast<int>(kLayerCount), [&](int i) {
    if (in[i].dst)
      unpack(kGBufferLayers[i].name, in[i].layer->compression(), in[i].layer->shuffle(), in[i].data,
             {in[i].dst, in[i].raw});
  });

  // Every offset, object id and light bit a later reader will use, and the trees' shape
  // that it walks: each tile's nodes between its start and the next tile's, exactly its
  // pixels' trees, no node below a miss or the depth limit.
  if (g->tile_start[0] != 0 || g->tile_start[shape.tiles] != shape.nodes)
    fail(Kind::Inconsistent, what + ": the tile starts run from " + std::to_string(g->tile_start[0]) + " to " +
                                 std::to_string(g->tile_start[shape.tiles]) + ", not 0 to " +
                                 std::to_string(shape.nodes));
  const std::uint32_t lights_mask = (1u << shape.lights) - 1u;
  const std::size_t objects = std::min(limits.object_count, GBuffer::kMaxObjects);
  // Each node alone, in one flat pass over raw 16-bit lanes that the compiler vectorises:
  // its object in range (or a miss), no light bits beyond the scene's, a children mask of
  // the two child bits at most, and none below a miss.
  const std::uint16_t object_end = static_cast<std::uint16_t>(objects);  // <= kMaxObjects
  const std::uint16_t other_lights = static_cast<std::uint16_t>(~lights_mask);
  const std::uint16_t* objs = g->object.data();
  const std::uint16_t* vis = g->visible.data();
  const std::uint8_t* masks = g->children.data();
  auto nodes_bad = [=](std::size_t begin, std::size_t end) {
    std::uint16_t any = 0;
    for (std::size_t n = begin; n < end; ++n) {
      const std::uint16_t obj = objs[n], kids = masks[n];
      const std::uint16_t miss = obj == GBuffer::kMiss;
      any |= ((obj >= object_end) & !miss) | ((vis[n] & other_lights) != 0) |
             (kids > (kReflectedChild | kRefractedChild)) | ((kids != 0) & miss);
    }
    return any != 0;
  };
  auto node_problem = [&](std::size_t n) -> std::string {
    const std::uint16_t obj = g->object[n];
    const std::uint8_t kids = g->children[n];
    if (obj >= objects && obj != GBuffer::kMiss)
      return "object " + std::to_string(obj) + " out of range (" + std::to_string(limits.object_count) + " objects)";
    if (g->visible[n] & ~lights_mask) return "light bits beyond the scene's " + std::to_string(shape.lights) + " lights";
    if (kids > (kReflectedChild | kRefractedChild)) return "a children mask of " + std::to_string(kids);
    return "children below a miss";
  };
  constexpr std::size_t kChunk = 1 << 16;
  std::atomic<std::size_t> bad_node{std::numeric_limits<std::size_t>::max()};
  tbb::parallel_for(std::size_t{0}, (shape.nodes + kChunk - 1) / kChunk, [&](std::size_t c) {
    const std::size_t begin = c * kChunk, end = std::min(shape.nodes, begin + kChunk);
    if (!nodes_bad(begin, end)) return;
    std::size_t n = begin;
    while (!nodes_bad(n, n + 1)) ++n;
    std::size_t seen = bad_node.load();
    while (n < seen && !bad_node.compare_exchange_weak(seen, n)) {
    }
  });
  if (const std::size_t n = bad_node.load(); n != std::numeric_limits<std::size_t>::max())
    fail(Kind::Inconsistent, what + ": node " + std::to_string(n) + " has " + node_problem(n));

  // The trees' shape, from the children masks alone (each valid now).
  std::atomic<std::size_t> bad{std::numeric_limits<std::size_t>::max()};
  auto tile_problem = [&](std::size_t t) -> std::string {
    const std::size_t begin = g->tile_start[t], end = g->tile_start[t + 1];
    if (end < begin || end > shape.nodes) return "its node range " + std::to_string(begin) + ".." + std::to_string(end) + " is out of order";
    const TileRect r = tile_rect(width, height, t);
    if (end - begin < r.pixels()) return std::to_string(end - begin) + " nodes for " + std::to_string(r.pixels()) + " pixels";
    // Read in node order as the precompute wrote it: a node, then its children's subtrees.
    // A node's children are one level down; after a leaf, reading goes on at the deepest
    // level with a second child still to come (a bit of `pending`), or the pixel is done.
    std::size_t node = begin;
    for (std::size_t px = 0; px < r.pixels(); ++px)
      for (std::uint32_t level = 0, pending = 0;;) {
        if (node >= end) return "children past the tile's last node";
        const std::uint8_t kids = masks[node++];
        if (kids != 0) {
          if (level >= static_cast<std::uint32_t>(depth)) return "children below the depth limit";
          ++level;
          pending |= static_cast<std::uint32_t>(child_count(kids) == 2) << level;
          continue;
        }
        if (pending == 0) break;
        level = static_cast<std::uint32_t>(std::bit_width(pending)) - 1u;
        pending &= ~(1u << level);
      }
    if (node != end) return std::to_string(end - node) + " nodes that no pixel's tree holds";
    return {};
  };
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, shape.tiles, 16), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t t = r.begin(); t != r.end(); ++t)
      if (!tile_problem(t).empty()) {
        std::size_t seen = bad.load();
        while (t < seen && !bad.compare_exchange_weak(seen, t)) {
        }
        return;
      }
  });
  if (const std::size_t t = bad.load(); t != std::numeric_limits<std::size_t>::max())
    fail(Kind::Inconsistent, what + ": tile " + std::to_string(t) + " has " + tile_problem(t));

  const std::span<const float> tile_floats{reinterpret_cast<const float*>(g->tile_beams.data()),
                                           g->tile_beams.size() * kBeamFloats};
  for (float v : tile_floats)
    if (std::isnan(v)) fail(Kind::Inconsistent, what + ": tile bounds hold NaN");

  // A candidate names its selection; the frame of a view state leaves it to the receiver.
  g->state.selection = decode_selection(f.selection(), limits);
  if (f.hint_serial() == 0 && !g->state.selection.empty())
    fail(Kind::Inconsistent, what + " names a selection but no hints");
  if (f.hint_serial() != 0 && g->state.selection.empty())
    fail(Kind::Inconsistent, what + ": a candidate frame without its selection");

  FrameMsg out;
  out.hint_serial = f.hint_serial();
  out.state_version = f.state_version();
  out.view_id = f.view_id();
  out.compute_ms = f.compute_ms();
  out.sent_ns = f.sent_ns();
  out.gbuffer = std::move(g);
  return out;
}

}  // namespace detail

std::vector<std::uint8_t> encode(const PassMsg& m, Compression compression) {
  const Image& img = m.radiance;
  Packed packed;
  packed.raw = as_bytes_of(std::span<const glm::vec3>(img.pixels()));
  packed.lane = scalar_bytes(Element::F32x3);
  pack(packed, compression);
  fb::FlatBufferBuilder b(256 + packed.bytes().size());
  const auto name = b.CreateString("radiance");
  b.ForceVectorAlignment(packed.bytes().size(), 1, 16);
  const auto data = b.CreateVector(packed.bytes().data(), packed.bytes().size());
  const auto layer =
      wire::CreateLayer(b, name, wire::Encoding::F32x3, packed.compression, packed.raw.size(), data, packed.shuffle);
  const auto body = wire::CreatePass(b, m.rest_serial, m.view_id, m.sample, to_uint(img.width(), "pass width"),
                                     to_uint(img.height(), "pass height"), m.compute_ms, m.sent_ns, layer);
  return finish(b, wire::Body::Pass, body);
}

namespace {

// A frame's layers, checked and compressed, ready to be laid out.
struct PackedFrame {
  std::array<Packed, kLayerCount> layers;
  std::size_t bound = 1024;  // bytes the message takes at most
};

PackedFrame pack_frame(const GBuffer& g, Compression compression) {
  const int width = g.width(), height = g.height(), depth = g.state.depth;
  if (width <= 0 || height <= 0 || depth < 0 || depth > kMaxDepth || g.nodes() > std::numeric_limits<std::uint32_t>::max())
    throw Error("cannot encode a G-buffer of size " + std::to_string(width) + "x" + std::to_string(height) +
                " depth " + std::to_string(depth) + " with " + std::to_string(g.nodes()) + " nodes");
  const std::size_t lights = static_cast<std::size_t>(std::max(0, g.light_count));
  if (lights > static_cast<std::size_t>(kMaxLights) || !g.consistent())
    throw Error("cannot encode an inconsistent G-buffer (layer or tile sizes do not match its size)");
  PackedFrame out;
  for (int i = 0; i < kLayerCount; ++i) {
    out.layers[i].raw = g.layer_bytes(i);
    out.layers[i].lane = scalar_bytes(kGBufferLayers[i].element);
  }
  tbb::parallel_for(0, static_cast<int>(kLayerCount), [&](int i) { pack(out.layers[i], compression); });
  for (const Packed& p : out.layers) out.bound += p.bytes().size() + 64;
  if (out.bound >= FLATBUFFERS_MAX_BUFFER_SIZE)
    throw Error("frame too large for one message: " + std::to_string(out.bound) + " bytes");
  return out;
}

// Lays the frame out in `b`. With `holes`, the layers' data is left unwritten and where
// each layer's data lies is recorded instead.
void build_frame(fb::FlatBufferBuilder& b, const GBuffer& g, const PackedFrame& packed,
                 std::array<std::uint8_t*, kLayerCount>* holes, std::uint64_t state_version, std::uint32_t view_id,
                 float compute_ms, std::uint64_t sent_ns, std::uint64_t hint_serial = 0) {
  std::vector<fb::Offset<wire::Layer>> layers;
  for (int i = 0; i < kLayerCount; ++i) {
    const auto name = b.CreateString(kGBufferLayers[i].name);
    const std::span<const std::uint8_t> bytes = packed.layers[i].bytes();
    // Aligned so that the receiver can read an uncompressed layer in place.
    b.ForceVectorAlignment(bytes.size(), 1, 16);
    std::uint8_t* dst = nullptr;
    const auto data = b.CreateUninitializedVector(bytes.size(), 1, &dst);
    if (holes)
      (*holes)[i] = dst;
    else if (!bytes.empty())
      std::memcpy(dst, bytes.data(), bytes.size());
    layers.push_back(wire::CreateLayer(b, name, encoding_of(kGBufferLayers[i].element),
                                       packed.layers[i].compression, packed.layers[i].raw.size(), data,
                                       packed.layers[i].shuffle));
  }
  const wire::Camera camera = to_wire(g.state.camera);
  const auto body = wire::CreateFrameDirect(
      b, state_version, view_id, &camera, static_cast<std::uint32_t>(g.width()),
      static_cast<std::uint32_t>(g.height()), static_cast<std::uint32_t>(g.state.depth),
      static_cast<std::uint32_t>(g.nodes()), static_cast<std::uint32_t>(g.shape().lights), compute_ms, sent_ns,
      &layers, hint_serial, hint_serial ? &g.state.selection : nullptr);
  wire::FinishMessageBuffer(b, wire::CreateMessage(b, wire::Body::Frame, body.Union()));
}

// Memory that is never touched unless written: laying a frame out with its layers' data
// left unwritten costs no page faults for the data.
class UntouchedAllocator : public fb::Allocator {
 public:
  std::uint8_t* allocate(std::size_t size) override { return new std::uint8_t[size]; }
  void deallocate(std::uint8_t* p, std::size_t) override { delete[] p; }
};

}  // namespace

std::vector<std::uint8_t> encode_frame(const GBuffer& g, std::uint64_t state_version, std::uint32_t view_id,
                                       Compression compression, float compute_ms, std::uint64_t sent_ns,
                                       std::vector<std::uint8_t> reuse, std::uint64_t hint_serial) {
  PackedFrame packed = pack_frame(g, compression);
  packed.bound += g.state.selection.size() * sizeof(ObjectId);
  VectorAllocator allocator(std::move(reuse));  // outlives the builder, which returns its memory to it
  fb::FlatBufferBuilder b(packed.bound, &allocator);
  build_frame(b, g, packed, nullptr, state_version, view_id, compute_ms, sent_ns, hint_serial);
  return allocator.take(b.GetBufferPointer(), b.GetSize());
}

std::size_t encode_frame_into(const GBuffer& g, std::uint64_t state_version, std::uint32_t view_id,
                              Compression compression, float compute_ms, std::uint64_t sent_ns,
                              const std::function<std::span<std::uint8_t>(std::size_t)>& place) {
  const PackedFrame packed = pack_frame(g, compression);
  // The message laid out without the layers' data (a few hundred bytes written), then
  // copied into the slot piece by piece: the layout between the layers, and each layer
  // straight from the G-buffer. One copy of the data, no builder's buffer in between.
  UntouchedAllocator untouched;
  fb::FlatBufferBuilder b(packed.bound, &untouched);
  std::array<std::uint8_t*, kLayerCount> holes{};
  build_frame(b, g, packed, &holes, state_version, view_id, compute_ms, sent_ns);
  const std::uint8_t* const layout = b.GetBufferPointer();
  const std::size_t size = b.GetSize();
  const std::span<std::uint8_t> slot = place(size);
  if (slot.size() < size)
    throw Error("a slot of " + std::to_string(slot.size()) + " bytes for a frame of " + std::to_string(size));
  std::array<int, kLayerCount> order;
  for (int i = 0; i < kLayerCount; ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](int x, int y) { return holes[x] < holes[y]; });
  std::size_t at = 0;  // offset in the message of the next byte of layout to copy
  for (int i : order) {
    const std::size_t hole = static_cast<std::size_t>(holes[i] - layout);
    if (hole < at || hole + packed.layers[i].bytes().size() > size) throw Error("a frame's layers overlap in its layout");
    std::memcpy(slot.data() + at, layout + at, hole - at);
    at = hole + packed.layers[i].bytes().size();
  }
  std::memcpy(slot.data() + at, layout + at, size - at);
  // The layers in pieces, so that the threads' shares are even: the radiance alone is
  // nearly half of a frame.
  constexpr std::size_t kPiece = std::size_t{1} << 20;
  struct Piece {
    std::uint8_t* to;
    const std::uint8_t* from;
    std::size_t n;
  };
  std::vector<Piece> pieces;
  for (int i = 0; i < kLayerCount; ++i) {
    const std::span<const std::uint8_t> bytes = packed.layers[i].bytes();
    std::uint8_t* const to = slot.data() + (holes[i] - layout);
    for (std::size_t k = 0; k < bytes.size(); k += kPiece)
      pieces.push_back({to + k, bytes.data() + k, std::min(kPiece, bytes.size() - k)});
  }
  tbb::parallel_for(std::size_t{0}, pieces.size(),
                    [&](std::size_t k) { std::memcpy(pieces[k].to, pieces[k].from, pieces[k].n); });
  return size;
}

std::vector<std::uint8_t> encode(const FrameMsg& m, Compression compression) {
  if (!m.gbuffer) throw Error("cannot encode a frame without a G-buffer");
  return encode_frame(*m.gbuffer, m.state_version, m.view_id, compression, m.compute_ms, m.sent_ns, {},
                      m.hint_serial);
}

bool stamp_sent(std::span<std::uint8_t> message, std::uint64_t sent_ns) {
  // The sender's own bytes: the identifier and the body's type are enough to know them.
  if (message.size() < 8 || !wire::MessageBufferHasIdentifier(message.data())) return false;
  wire::Message* m = wire::GetMutableMessage(message.data());
  if (m->body_type() != wire::Body::Frame) return false;
  return static_cast<wire::Frame*>(m->mutable_body())->mutate_sent_ns(sent_ns);
}

std::size_t frame_bytes(int width, int height, int depth, int lights) {
  if (width <= 0 || height <= 0 || depth < 0 || depth > kMaxDepth || lights < 0) return 0;
  // Sparse trees cost the rays traced, known once traced: before, the least a frame of
  // this size takes, one node a pixel (its primary).
  const std::size_t pixels = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  const LayerShape shape{pixels, pixels, tile_count(width, height), static_cast<std::size_t>(lights)};
  // The frame's table and each layer's (name, sizes, alignment padding): well under these.
  std::size_t bytes = 4096;
  for (int layer = 0; layer < kLayerCount; ++layer) bytes += shape.bytes(layer) + 256;
  return bytes;
}

}  // namespace splitray::protocol
