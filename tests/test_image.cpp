#include <gtest/gtest.h>

#include "core/error.h"
#include "core/image.h"
#include "tests/test_util.h"

namespace splitray {
namespace {

Image gradient(int w, int h) {
  Image img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img.at(x, y) = {x / float(w), y / float(h), 0.123456789f * (x + y) + 0.5f};
  return img;
}

TEST(Image, ExrFloatRoundTripIsExact) {
  test::TempDir dir;
  const Image img = gradient(37, 21);
  write_image(dir.file("a.exr"), img);
  const Image back = read_exr(dir.file("a.exr"));
  ASSERT_EQ(back.width(), 37);
  ASSERT_EQ(back.height(), 21);
  EXPECT_EQ(max_abs_diff(img, back), 0.0f);
}

TEST(Image, ExrHalfRoundTripIsClose) {
  test::TempDir dir;
  const Image img = gradient(16, 8);
  write_image(dir.file("h.exr"), img, ExrPixel::Half);
  const Image back = read_exr(dir.file("h.exr"));
  EXPECT_GT(max_abs_diff(img, back), 0.0f);
  EXPECT_LT(max_abs_diff(img, back), 5e-3f);
}

TEST(Image, PngIsSrgbEncoded) {
  test::TempDir dir;
  Image img(3, 2);
  img.at(0, 0) = {0.0f, 0.5f, 1.0f};
  img.at(1, 0) = {0.21586f, 2.0f, -1.0f};  // linear 0.21586 is sRGB 128/255; out-of-range values clamp
  img.at(2, 1) = {0.0031308f, 0.0f, 0.0f};
  write_image(dir.file("a.png"), img);
  const Image8 back = read_png(dir.file("a.png"));
  ASSERT_EQ(back.width, 3);
  ASSERT_EQ(back.height, 2);
  EXPECT_EQ(back.rgb, to_srgb8(img).rgb);
  EXPECT_EQ(back.rgb[0], 0);
  EXPECT_EQ(back.rgb[1], 188);
  EXPECT_EQ(back.rgb[2], 255);
  EXPECT_EQ(back.rgb[3], 128);
  EXPECT_EQ(back.rgb[4], 255);
  EXPECT_EQ(back.rgb[5], 0);
}

TEST(Image, UnknownExtensionAndUnreadableFilesAreErrors) {
  test::TempDir dir;
  EXPECT_THROW(write_image(dir.file("a.jpg"), gradient(2, 2)), Error);
  test::write_text(dir.file("bad.exr"), "not an exr");
  EXPECT_THROW(read_exr(dir.file("bad.exr")), Error);
  EXPECT_THROW(read_png(dir.file("missing.png")), Error);
}

}  // namespace
}  // namespace splitray
