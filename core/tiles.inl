// Tiles in parallel with TBB; each tile is computed by one task, so results never depend
// on the thread count as long as f writes only its own pixels.
#pragma once

#include <algorithm>

#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>

namespace splitray {

template <class F>
void for_each_tile(int width, int height, F&& f) {
  const int tiles_x = (width + kTileSize - 1) / kTileSize;
  const int tiles_y = (height + kTileSize - 1) / kTileSize;
  tbb::parallel_for(tbb::blocked_range2d<int>(0, tiles_y, 1, 0, tiles_x, 1), [&](const tbb::blocked_range2d<int>& r) {
    for (int ty = r.rows().begin(); ty != r.rows().end(); ++ty)
      for (int tx = r.cols().begin(); tx != r.cols().end(); ++tx) {
        const int x0 = tx * kTileSize, y0 = ty * kTileSize;
        f(x0, y0, std::min(x0 + kTileSize, width), std::min(y0 + kTileSize, height));
      }
  });
}

}  // namespace splitray
