// The interaction path: each frame, trace O where it is in front, test R's stored rays
// against O alone, re-trace the subtrees O cuts, drop the light terms O blocks, and
// composite. For a camera at rest the image equals the full trace of the scene.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "core/gbuffer.h"
#include "core/tracer.h"

namespace splitray {

struct UpdateStats {
  RayCounts o_tests;       // Embree queries against O alone, by the kind of ray tested
  RayCounts retraced;      // rays traced against the whole scene: I(O) and the subtrees O cuts
  std::uint64_t rebuilt = 0;         // R hits rebuilt by a query against their object alone
  std::uint64_t o_pixels = 0;        // pixels where O is in front
  std::uint64_t updated_pixels = 0;  // pixels of R whose reflections, refractions or shadows changed
  std::uint64_t tested_pixels = 0;   // pixels whose stored rays were tested one by one
  std::uint64_t tiles_tested = 0;    // tiles whose bounds O's bounds touched

  UpdateStats& operator+=(const UpdateStats& o);
};

// What a pixel of the composite shows, for the paper's figure 3a view.
enum class PixelClass : std::uint8_t { Reused = 0, Updated = 1, Object = 2 };

class SplitFrame {
 public:
  // Keeps `gbuffer` and an instance set of its selection O until destroyed or reset.
  SplitFrame(Scene& scene, std::shared_ptr<const GBuffer> gbuffer);
  // Starts over from another G-buffer, keeping this frame's memory where sizes allow.
  void reset(std::shared_ptr<const GBuffer> gbuffer);
  // Lets go of the G-buffer (so that a precompute may recycle it); update() needs a reset.
  void detach() { g_.reset(); }
  ~SplitFrame();
  SplitFrame(const SplitFrame&) = delete;
  SplitFrame& operator=(const SplitFrame&) = delete;

  // Renders the frame for O at its current transforms. The G-buffer must serve the
  // scene's state (ViewState::serves); throws splitray::Error otherwise.
  UpdateStats update();

  const Image& image() const { return frame_; }
  const std::vector<PixelClass>& classes() const { return classes_; }
  const GBuffer* gbuffer() const { return g_.get(); }
  const InstanceSet& o_set() const { return *o_set_; }
  // The figure 3a view: O's pixels, R's updated pixels, R's reused pixels in three colours.
  Image debug_image() const;

  // Which of some pixels' stored rays O may meet: the reflected and refracted segments,
  // and the shadow rays to each light (a bit each).
  struct Reach {
    bool segments = false;
    LightMask shadows = 0;
    bool any() const { return segments || shadows != 0; }
  };
  // A stored ray as culling sees it: a segment from `org` along `dir` for s in [0, smax],
  // widened by its margins, of beam `beam` (0: reflected or refracted; 1 + l: a shadow ray
  // to light l), from the primary's hit or (deep) from a later one.
  struct StoredRay {
    glm::vec3 org, dir;
    float smax, position_margin, dir_margin;
    std::uint16_t beam;
    bool deep;
  };
  // A tile's culling aid, built from the G-buffer the first time a frame tests the tile's
  // stored rays and kept until the next reset: each pixel's first node and its stored rays
  // decoded, the pixels in the order of their 4x4 blocks (pixel j's rays are
  // rays[ray_start[j] .. ray_start[j + 1]]), and for each block the bounds of its stored
  // rays: of those from its primaries' hits, then of those from later hits, each laid out
  // as the tile's beams. (Rays after a bounce scatter: apart, they leave the first ones'
  // bounds as tight as at depth 1.)
  struct TileBlocks {
    bool built = false;
    std::vector<std::uint32_t> first;
    std::vector<std::uint32_t> ray_start;
    std::vector<StoredRay> rays;
    std::vector<Beam> beams;
  };

 private:
  Scene& scene_;
  std::shared_ptr<const GBuffer> g_;
  const InstanceSet* o_set_ = nullptr;
  Image frame_;                              // I(R) with this frame's changes
  std::vector<PixelClass> classes_;
  std::vector<std::vector<std::uint32_t>> dirty_;  // per tile: pixels changed last frame
  std::vector<TileBlocks> blocks_;                 // per tile, built when first tested
  std::vector<Reach> tile_reach_;      // this frame's, per tile: which of its stored rays' bounds reach O's
  std::vector<std::uint32_t> tested_;  // the tiles whose pixels this frame tests
};

}  // namespace splitray
