// R's G-buffers: for each pixel, the ray tree that the precompute traced against R (the
// scene without the manipulated objects O), stored compactly enough to be tested against
// O every frame and rebuilt exactly where O changes it.
//
// A node of a pixel's tree is one ray segment; only traced nodes are stored, depth-first
// (a node, its reflected subtree, its refracted subtree), so a G-buffer costs the rays it
// traced, not 2^(D+1) a pixel. A tile's nodes lie together (gbuffer_layout.h). What a
// node stores:
//   - the object R's closest hit lies on (or kMiss): with the exact ray, rebuilt from the
//     parent, a query against that object alone gives back R's hit bit for bit (t, u, v,
//     triangle), so nothing else of the hit needs storing;
//   - its R-visible lights (one bit each): the shadow rays that O may now block;
//   - which children follow it: the shading rebuilt from R's hit spawns the same ones;
//   - for culling only, an approximate segment: the primary's exact t; for secondary
//     nodes an octahedral direction (2 x 16 bit) and a half-float length. Culling widens
//     every test by a margin that covers these approximations (kCullMargin).
// Layers are structs of arrays, one plane per field.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <type_traits>
#include <utility>
#include <vector>

#include <glm/glm.hpp>

#include "core/gbuffer_layout.h"
#include "core/image.h"
#include "core/scene.h"
#include "core/shading.h"
#include "core/tiling.h"

namespace splitray {

// An allocator that leaves new elements uninitialised: the precompute writes every entry
// itself, tile by tile in parallel, instead of paying for a serial zero fill first.
template <class T>
struct NoInitAllocator : std::allocator<T> {
  template <class U>
  struct rebind {
    using other = NoInitAllocator<U>;
  };
  NoInitAllocator() = default;
  template <class U>
  NoInitAllocator(const NoInitAllocator<U>&) noexcept {}
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    if constexpr (sizeof...(Args) == 0)
      ::new (static_cast<void*>(p)) U;
    else
      ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};
template <class T>
using Layer = std::vector<T, NoInitAllocator<T>>;

// How many children a node's mask (kReflectedChild | kRefractedChild, nothing else: the
// precompute writes no other bits and the decoder refuses them) says follow it: the
// popcount of two bits, without the library call that std::popcount is on baseline x86-64.
constexpr int child_count(std::uint8_t mask) { return mask - (mask >> 1); }
static_assert(child_count(0) == 0 && child_count(kReflectedChild) == 1 && child_count(kRefractedChild) == 1 &&
              child_count(kReflectedChild | kRefractedChild) == 2);

// The deepest ray tree the split path stores is the full tracer's (kMaxDepth); a pixel's
// tree holds at most node_count(depth) nodes, in practice far fewer: only those traced.
inline constexpr int node_count(int depth) { return (2 << depth) - 1; }
// What a memory budget is estimated from, before any tracing: the bytes a pixel of a
// G-buffer of `depth` takes in its layers (gbuffer_layout.h; the tiles' few aside) if its
// tree has 1 + min(depth, 2) nodes. Sparse trees cost the rays traced: a real scene has
// fewer (the demo at depth 3 and 8: 1.5 and 2.6 nodes a pixel); a hall of mirrors more.
inline std::size_t gbuffer_bytes_per_pixel(int depth) {
  const std::size_t nodes = 1 + static_cast<std::size_t>(depth < 2 ? depth : 2);
  return LayerShape{1, nodes, 0, 0}.total_bytes();
}

// Relative error allowed for the approximate segments (half floats: 2^-11 = 4.9e-4;
// octahedral 16-bit directions: < 2e-4, tested), with room to spare; and the absolute part, in units of
// the scene's epsilon (rays start that far off their surfaces).
inline constexpr float kCullMargin = 1.5e-3f;
inline constexpr float kCullEpsilons = 64.0f;
inline constexpr float kDirMargin = 2e-3f;

// What a G-buffer was computed for. It may be used only for the same camera, size,
// depth and selection, with every object of R where it was (O may have moved).
struct ViewState {
  Camera camera;
  int width = 0, height = 0, depth = 1;
  std::vector<ObjectId> selection;     // O, sorted, no duplicates
  std::vector<glm::mat4> transforms;   // of every object at precompute time
  // A band's (precompute over some tile rows): the whole view's height, and the view's
  // pixel row where the band's `height` rows start. 0 and 0: the whole view. A band serves
  // nothing alone; assemble_bands (core/row_bands.h) makes the view's G-buffer of them.
  int view_height = 0, band_top = 0;

  // Whether a G-buffer of this state serves `scene` now, seen from `camera`.
  bool serves(const Scene& scene, const Camera& camera, int width, int height, int depth,
              const std::vector<ObjectId>& selection) const;
  // The same but for the camera: a G-buffer that may be warped to another camera.
  bool serves_another_camera(const Scene& scene, int width, int height, int depth,
                             const std::vector<ObjectId>& selection) const;
};

// A bundle of ray segments, bounded conservatively: the points origin + s * dir for some
// origin in `origin`, direction in `dir` and s in [0, tmax] (tmax infinite for rays that
// leave the scene), all inside `box`. Directions need not be unit: a shadow ray to a
// point light is origin + s (light - origin), s in [0, 1], which keeps the bounds linear.
// One segment with its margins is a beam too.
struct Beam {
  Bounds origin, dir, box;
  float tmax = 0.0f;

  void add(const glm::vec3& org, const glm::vec3& direction, float t);
  // Grows the beam to hold what segment_may_hit(org, direction, smax, position_margin,
  // dir_margin, target) may meet (core/culling.h): a beam of several such segments may
  // hit every target that one of them may.
  void add_segment(const glm::vec3& org, const glm::vec3& direction, float smax, float position_margin,
                   float dir_margin);
  // Grows origins and box by position_margin, directions by dir_margin.
  void widen(float position_margin, float dir_margin);
  bool empty() const { return origin.empty(); }
  bool may_hit(const Bounds& target) const;
};

// A shadow ray from `origin` as a beam: to a point light, un-normalised over [0, 1]; to a
// directional light, unbounded.
void add_shadow_ray(Beam& beam, const Light& light, const glm::vec3& origin);

// A beam is 19 floats, as on the wire, so that received tile bounds are used in place.
static_assert(sizeof(Beam) == element_bytes(Element::Beam) && std::is_trivially_copyable_v<Beam>);

// One tile's trees while the precompute traces them, before they are laid out in place.
struct TileNodes {
  Layer<std::uint16_t> object, visible, t_half;
  Layer<std::uint8_t> children;
  Layer<std::uint32_t> dir_oct;
};

// The layers' memory, when a G-buffer owns it (the precompute's, or a decoded copy).
struct GBufferLayers {
  Layer<glm::vec3> radiance;
  Layer<float> primary_t;
  Layer<std::uint32_t> tile_start;
  Layer<std::uint16_t> object, visible, t_half;
  Layer<std::uint8_t> children;
  Layer<std::uint32_t> dir_oct;
  Layer<Beam> tile_beams;
  std::vector<TileNodes> scratch;  // the precompute's, per tile; kept for the next one
};

// Where one pixel's tree lies: its primary is node `first`; a secondary node i's
// approximate segment is at dir_oct[i - shift] (shift: the pixel's place in node order + 1).
struct TreeAt {
  int x, y;
  std::size_t pixel;         // y * width + x
  std::size_t first, shift;  // nodes
};

// The layers are views: into its own GBufferLayers, or into memory that `external`
// keeps alive (a frame received from a precompute node, read in place). Sizes per layer:
// gbuffer_layout.h.
struct GBuffer {
  static constexpr std::uint16_t kMiss = 0xFFFF;  // the ray left the scene (R has no hit)
  static constexpr std::size_t kMaxObjects = 0xFFFD;

  ViewState state;
  int tiles_x = 0, tiles_y = 0;

  std::span<const glm::vec3> radiance;       // 12 B/px: the pixel against R alone, I(R)
  std::span<const float> primary_t;          //  4 B/px: R's primary hit distance (exact)
  std::span<const std::uint32_t> tile_start;  //  4 B/tile: its first node
  std::span<const std::uint16_t> object;      //  2 B/node
  std::span<const std::uint16_t> visible;     //  2 B/node: R-visible lights
  std::span<const std::uint8_t> children;     //  1 B/node: kReflectedChild | kRefractedChild
  std::span<const std::uint32_t> dir_oct;     //  4 B/secondary node
  std::span<const std::uint16_t> t_half;      //  2 B/secondary node
  // Conservative bounds of each 16x16 tile's stored secondary and shadow rays (not its
  // primaries, which O's screen rectangle covers): per tile, beams_per_tile() beams,
  // [0] for every reflected and refracted segment, [1 + l] for the R-visible shadow rays
  // to light l. About 1 B/px with 2 lights.
  std::span<const Beam> tile_beams;
  int light_count = 0;

  std::shared_ptr<GBufferLayers> layers;    // owned memory, or null
  std::shared_ptr<const void> external;     // memory of a received frame, or null

  std::size_t pixels() const { return radiance.size(); }
  std::size_t nodes() const { return object.size(); }
  std::size_t tiles() const { return static_cast<std::size_t>(tiles_x) * tiles_y; }
  int beams_per_tile() const { return 1 + light_count; }
  std::span<const Beam> tile(std::size_t t) const {
    return tile_beams.subspan(t * beams_per_tile(), static_cast<std::size_t>(beams_per_tile()));
  }
  int width() const { return state.width; }
  int height() const { return state.height; }

  // The node after the subtree that starts at `node` (the children masks say its extent).
  std::size_t subtree_end(std::size_t node) const {
    for (int open = 1; open > 0; ++node) open += child_count(children[node]) - 1;
    return node;
  }
  // Calls f(TreeAt) for each pixel of tile t, in node order.
  template <class F>
  void for_each_tree(std::size_t t, F&& f) const {
    const TileRect r = tile_rect(width(), height(), t);
    std::size_t node = tile_start[t], ordinal = r.first_pixel;
    for (int y = r.y0; y < r.y1; ++y)
      for (int x = r.x0; x < r.x1; ++x, ++ordinal) {
        const TreeAt at{x, y, static_cast<std::size_t>(y) * width() + x, node, ordinal + 1};
        node = subtree_end(node);
        f(at);
      }
  }

  // What the layers should hold for this G-buffer's size, nodes and lights.
  LayerShape shape() const;
  // Whether every layer and the tile grid have the sizes that shape() says.
  bool consistent() const;
  // Layer `layer` (kGBufferLayers' numbering) as bytes.
  std::span<const std::uint8_t> layer_bytes(int layer) const;
  // Bytes stored per pixel over all layers (tiles amortised).
  double bytes_per_pixel() const;
};

// Calls f(layer, view, storage) for each layer in kGBufferLayers' order, with the
// GBuffer's typed view and the GBufferLayers vector that may own its memory.
template <class F>
void visit_layers(GBuffer& g, GBufferLayers& own, F&& f) {
  f(kRadiance, g.radiance, own.radiance);
  f(kPrimaryT, g.primary_t, own.primary_t);
  f(kTileStart, g.tile_start, own.tile_start);
  f(kObject, g.object, own.object);
  f(kVisible, g.visible, own.visible);
  f(kChildren, g.children, own.children);
  f(kDirOct, g.dir_oct, own.dir_oct);
  f(kTHalf, g.t_half, own.t_half);
  f(kTiles, g.tile_beams, own.tile_beams);
}

std::uint32_t encode_oct(const glm::vec3& unit);
glm::vec3 decode_oct(std::uint32_t code);
std::uint16_t encode_half(float x);
float decode_half(std::uint16_t h);

// The multi-layer EXR of the paper's figure 2: for the primary hits (no prefix) and the
// reflection hits ("reflection."): P.X P.Y P.Z, Z (distance), N.X N.Y N.Z, objectId,
// materialId; plus R G B, I(R). Normals and materials are rebuilt from the stored trees.
void write_gbuffer_exr(const std::string& path, const Scene& scene, const GBuffer& gbuffer);

}  // namespace splitray
