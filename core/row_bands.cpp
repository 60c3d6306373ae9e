#include "core/row_bands.h"

#include <algorithm>
#include <array>
#include <cstring>
#include <limits>
#include <string>

#include <tbb/parallel_for.h>

#include "core/error.h"

namespace splitray {

namespace {

// Whether band `b` may follow the bands above it (`first` the top one) at row `top`.
std::string band_problem(const GBuffer& first, const GBuffer& b, int top) {
  const ViewState& s = b.state;
  const int view_height = first.state.view_height;
  if (s.view_height != view_height || s.band_top != top)
    return "a band of rows " + std::to_string(s.band_top) + ".." + std::to_string(s.band_top + s.height) + " of " +
           std::to_string(s.view_height) + " where rows from " + std::to_string(top) + " of " +
           std::to_string(view_height) + " are due";
  if (top % kTileSize != 0 || (top + s.height != view_height && s.height % kTileSize != 0))
    return "a band not aligned to tile rows";
  if (s.camera != first.state.camera || s.width != first.state.width || s.depth != first.state.depth ||
      s.selection != first.state.selection || s.transforms != first.state.transforms ||
      b.light_count != first.light_count)
    return "bands of different states";
  if (!b.consistent()) return "a band whose layers do not match its size";
  return {};
}

}  // namespace

std::shared_ptr<GBuffer> assemble_bands(std::span<const std::shared_ptr<const GBuffer>> bands,
                                        std::shared_ptr<GBuffer> recycle) {
  if (bands.empty()) throw Error("no bands to assemble a view of");
  const GBuffer& first = *bands.front();
  if (first.state.view_height <= 0) throw Error("assembling bands: the first is a whole view, not a band");
  // Where each band's pixels, nodes and tiles start in the view's layers.
  struct At {
    std::size_t pixels = 0, nodes = 0, tiles = 0;
  };
  std::vector<At> at(bands.size() + 1);
  int top = 0;
  for (std::size_t i = 0; i < bands.size(); ++i) {
    const GBuffer& b = *bands[i];
    if (const std::string why = band_problem(first, b, top); !why.empty()) throw Error("assembling bands: " + why);
    top += b.state.height;
    at[i + 1] = {at[i].pixels + b.pixels(), at[i].nodes + b.nodes(), at[i].tiles + b.tiles()};
  }
  if (top != first.state.view_height)
    throw Error("assembling bands: they end at row " + std::to_string(top) + " of " +
                std::to_string(first.state.view_height));
  if (at.back().nodes > std::numeric_limits<std::uint32_t>::max())
    throw Error("assembling bands: the view's ray trees exceed 2^32 nodes");

  auto g = std::make_shared<GBuffer>();
  if (recycle && recycle.use_count() == 1 && recycle->layers && recycle->layers.use_count() == 1)
    g->layers = std::move(recycle->layers);
  else
    g->layers = std::make_shared<GBufferLayers>();
  g->state = first.state;
  g->state.height = top;
  g->state.view_height = g->state.band_top = 0;
  g->tiles_x = tiles_along(g->state.width);
  g->tiles_y = tiles_along(top);
  g->light_count = first.light_count;
  // The view's layers, sized by the layout's table; a band's part of each starts where the
  // bands above it end, which is their shape's size in bytes.
  const std::size_t lights = static_cast<std::size_t>(g->light_count);
  auto shape_of = [&](const At& a) { return LayerShape{a.pixels, a.nodes, a.tiles, lights}; };
  const LayerShape shape = shape_of(at.back());
  std::array<std::uint8_t*, kLayerCount> dst{};
  visit_layers(*g, *g->layers, [&](int layer, auto& view, auto& storage) {
    storage.resize(shape.elements(layer));
    dst[layer] = reinterpret_cast<std::uint8_t*>(storage.data());
    view = storage;
  });
  std::uint32_t* tile_start = g->layers->tile_start.data();
  tbb::parallel_for(std::size_t{0}, bands.size(), [&](std::size_t i) {
    const GBuffer& b = *bands[i];
    const LayerShape above = shape_of(at[i]);
    for (int layer = 0; layer < kLayerCount; ++layer) {
      if (layer == kTileStart) continue;  // node numbers, made the view's below
      const std::span<const std::uint8_t> bytes = b.layer_bytes(layer);
      if (!bytes.empty()) std::memcpy(dst[layer] + above.bytes(layer), bytes.data(), bytes.size());
    }
    for (std::size_t t = 0; t < b.tiles(); ++t)
      tile_start[at[i].tiles + t] = static_cast<std::uint32_t>(at[i].nodes + b.tile_start[t]);
  });
  tile_start[shape.tiles] = static_cast<std::uint32_t>(shape.nodes);
  return g;
}

}  // namespace splitray
