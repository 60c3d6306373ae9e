// Row bands (sort-first): a view's G-buffer made of bands that precomputes of some tile
// rows each traced holds the same bytes as one precompute of the whole view, and so
// serves the split path exactly as that one would.
#include <cstring>

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>

#include "core/error.h"
#include "core/precompute.h"
#include "core/row_bands.h"
#include "core/scene_builders.h"
#include "core/split_update.h"

namespace splitray {
namespace {

constexpr int kBandsW = 64, kBandsH = 90;  // 90 rows: the bottom tile row is 10 pixels high

std::vector<std::shared_ptr<const GBuffer>> bands_of(Scene& scene, int bands, int depth,
                                                     const std::vector<ObjectId>& selection) {
  std::vector<std::shared_ptr<const GBuffer>> out;
  for (const TileRows& rows : split_rows(kBandsH, bands))
    out.push_back(
        precompute(scene, scene.camera(), kBandsW, kBandsH, depth, selection, nullptr, nullptr, rows));
  return out;
}

void expect_same_bytes(const GBuffer& a, const GBuffer& b) {
  ASSERT_TRUE(a.consistent());
  ASSERT_TRUE(b.consistent());
  EXPECT_EQ(a.state.height, b.state.height);
  EXPECT_EQ(a.state.view_height, b.state.view_height);
  for (int i = 0; i < kLayerCount; ++i) {
    const auto x = a.layer_bytes(i), y = b.layer_bytes(i);
    ASSERT_EQ(x.size(), y.size()) << kGBufferLayers[i].name;
    EXPECT_EQ(0, std::memcmp(x.data(), y.data(), x.size())) << kGBufferLayers[i].name;
  }
}

TEST(RowBands, SplitRowsCoverTheViewInTileRows) {
  EXPECT_EQ(split_rows(90, 2), (std::vector<TileRows>{{0, 3}, {3, 6}}));
  EXPECT_EQ(split_rows(90, 4), (std::vector<TileRows>{{0, 2}, {2, 4}, {4, 5}, {5, 6}}));
  EXPECT_EQ(split_rows(90, 9).size(), 6u);  // no band of no rows
  const TileRows last{5, 6};
  EXPECT_EQ(last.top(), 80);
  EXPECT_EQ(last.pixel_rows(90), 10);
  EXPECT_TRUE(TileRows{}.whole(90));
  EXPECT_FALSE((TileRows{3, 7}.valid(90)));
  EXPECT_FALSE((TileRows{3, 3}.valid(90)));
}

TEST(RowBands, AssembledBandsHoldTheWholeViewsBytes) {
  Scene scene(demo_scene());
  const std::vector<ObjectId> o = scene.desc().resolve("door");
  for (int depth : {1, 3}) {
    const auto whole = precompute(scene, scene.camera(), kBandsW, kBandsH, depth, o);
    EXPECT_EQ(whole->state.view_height, 0);
    for (int n : {1, 2, 3, 6}) {
      const auto bands = bands_of(scene, n, depth, o);
      if (n == 1) {
        // The band of every row is the whole view: the one code path.
        expect_same_bytes(*bands.front(), *whole);
        continue;
      }
      EXPECT_EQ(bands.front()->state.view_height, kBandsH);
      EXPECT_FALSE(bands.front()->state.serves(scene, scene.camera(), kBandsW, bands.front()->height(), depth,
                                               whole->state.selection));
      const auto view = assemble_bands(bands);
      expect_same_bytes(*view, *whole);
      EXPECT_TRUE(view->state.serves(scene, scene.camera(), kBandsW, kBandsH, depth, whole->state.selection));
    }
  }
}

TEST(RowBands, TheAssembledViewServesTheSplitPathExactly) {
  Scene scene(demo_scene());
  const std::vector<ObjectId> o = scene.desc().resolve("door");
  const int depth = 3;
  SplitFrame frame(scene, assemble_bands(bands_of(scene, 3, depth, o)));
  const Tracer full(scene, depth);
  for (int step = 0; step < 3; ++step) {
    for (ObjectId id : o)
      scene.set_transform(id, glm::translate(glm::mat4(1.0f), glm::vec3(0.15f, 0.0f, 0.1f)) * scene.transform(id));
    const UpdateStats st = frame.update();
    EXPECT_GT(st.o_pixels, 0u);
    EXPECT_LE(max_abs_diff(frame.image(), full.render(scene.camera(), kBandsW, kBandsH)), 1e-4f)
        << "step " << step;
  }
}

TEST(RowBands, BandsThatDoNotMakeAViewAreRefused) {
  Scene scene(demo_scene());
  auto bands = bands_of(scene, 3, 1, {});
  EXPECT_THROW(assemble_bands(std::span(bands).first(2)), Error);  // ends above the bottom
  std::swap(bands[0], bands[1]);
  EXPECT_THROW(assemble_bands(bands), Error);  // out of order
  std::swap(bands[0], bands[1]);
  auto other = bands_of(scene, 3, 2, {});  // another depth
  bands[2] = other[2];
  EXPECT_THROW(assemble_bands(bands), Error);
  const std::vector<std::shared_ptr<const GBuffer>> whole{
      precompute(scene, scene.camera(), kBandsW, kBandsH, 1, {})};
  EXPECT_THROW(assemble_bands(whole), Error);
  EXPECT_THROW(precompute(scene, scene.camera(), kBandsW, kBandsH, 1, {}, nullptr, nullptr, TileRows{4, 9}),
               Error);
}

}  // namespace
}  // namespace splitray
