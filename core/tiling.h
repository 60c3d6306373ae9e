// The image's tiles: 16x16 pixels, row-major, the unit of parallel work (pixel -> tile ->
// frame) and of the G-buffer's per-tile ray bounds. Every tile count and index is derived
// here, so the precompute, the update and the frame codec cannot disagree about them.
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>

namespace splitray {

inline constexpr int kTileSize = 16;

// Tiles along a side of `pixels` pixels.
inline constexpr int tiles_along(int pixels) { return (pixels + kTileSize - 1) / kTileSize; }
inline constexpr std::size_t tile_count(int width, int height) {
  return static_cast<std::size_t>(tiles_along(width)) * static_cast<std::size_t>(tiles_along(height));
}
// The row-major index of the tile that holds pixel (x, y).
inline constexpr std::size_t tile_index(int width, int x, int y) {
  return static_cast<std::size_t>(y / kTileSize) * static_cast<std::size_t>(tiles_along(width)) +
         static_cast<std::size_t>(x / kTileSize);
}

// Tile t's pixels: x in [x0, x1), y in [y0, y1); and how many pixels the tiles before it
// hold (tiles row-major, each tile's pixels row-major: the G-buffer's node order).
struct TileRect {
  int x0, y0, x1, y1;
  std::size_t first_pixel;
  std::size_t pixels() const { return static_cast<std::size_t>(x1 - x0) * static_cast<std::size_t>(y1 - y0); }
};
inline constexpr TileRect tile_rect(int width, int height, std::size_t t) {
  const int tx = static_cast<int>(t % static_cast<std::size_t>(tiles_along(width)));
  const int ty = static_cast<int>(t / static_cast<std::size_t>(tiles_along(width)));
  const int x0 = tx * kTileSize, y0 = ty * kTileSize;
  const int y1 = std::min(y0 + kTileSize, height);
  return {x0, y0, std::min(x0 + kTileSize, width), y1,
          static_cast<std::size_t>(y0) * static_cast<std::size_t>(width) +
              static_cast<std::size_t>(x0) * static_cast<std::size_t>(y1 - y0)};
}

// A band of an image's tile rows, [first, end): what one of several precompute nodes
// serving one view computes (sort-first, docs/walls.md). Tile rows are full image rows of
// tiles, so a band's tiles are a contiguous run of the G-buffer's tile-major layout. The
// default, end 0, is every row: the whole view is the band of all its rows.
struct TileRows {
  int first = 0, end = 0;

  int end_of(int height) const { return end == 0 ? tiles_along(height) : end; }
  bool whole(int height) const { return first == 0 && end_of(height) == tiles_along(height); }
  // The band's first pixel row, and how many pixel rows it holds, in an image `height` high.
  int top() const { return first * kTileSize; }
  int pixel_rows(int height) const { return std::min(end_of(height) * kTileSize, height) - top(); }
  bool valid(int height) const { return first >= 0 && first < end_of(height) && end_of(height) <= tiles_along(height); }
  bool operator==(const TileRows&) const = default;
};

// An image's tile rows in `bands` bands, top first, their counts differing by one at most
// (a band of no rows where there are more bands than tile rows is left out).
inline std::vector<TileRows> split_rows(int height, int bands) {
  const int rows = tiles_along(height);
  std::vector<TileRows> out;
  for (int b = 0, first = 0; b < bands; ++b) {
    const int end = first + rows / bands + (b < rows % bands ? 1 : 0);
    if (end > first) out.push_back({first, end});
    first = end;
  }
  return out;
}

// Runs f(x0, y0, x1, y1) over the image's tiles in parallel. Each tile is computed by one
// task, so results never depend on the thread count as long as f writes only its own pixels.
template <class F>
void for_each_tile(int width, int height, F&& f) {
  tbb::parallel_for(tbb::blocked_range2d<int>(0, tiles_along(height), 1, 0, tiles_along(width), 1),
                    [&](const tbb::blocked_range2d<int>& r) {
                      for (int ty = r.rows().begin(); ty != r.rows().end(); ++ty)
                        for (int tx = r.cols().begin(); tx != r.cols().end(); ++tx) {
                          const int x0 = tx * kTileSize, y0 = ty * kTileSize;
                          f(x0, y0, std::min(x0 + kTileSize, width), std::min(y0 + kTileSize, height));
                        }
                    });
}

}  // namespace splitray
