// Images in linear RGB, and their files: EXR (linear float32 or half) and PNG (sRGB, 8-bit).
// Every file is written whole or not at all (atomic_file.h): a failure leaves no truncated one.
#pragma once

#include <array>
#include <bit>
#include <cstdint>
#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace splitray {

class Image {
 public:
  Image() = default;
  Image(int width, int height, glm::vec3 fill = glm::vec3(0.0f))
      : width_(width), height_(height), pixels_(static_cast<std::size_t>(width) * height, fill) {}
  // Takes width * height pixels, rows top to bottom.
  Image(int width, int height, std::vector<glm::vec3> pixels)
      : width_(width), height_(height), pixels_(std::move(pixels)) {}

  int width() const { return width_; }
  int height() const { return height_; }
  glm::vec3& at(int x, int y) { return pixels_[static_cast<std::size_t>(y) * width_ + x]; }
  const glm::vec3& at(int x, int y) const { return pixels_[static_cast<std::size_t>(y) * width_ + x]; }
  const std::vector<glm::vec3>& pixels() const { return pixels_; }
  std::vector<glm::vec3>& pixels() { return pixels_; }

 private:
  int width_ = 0, height_ = 0;
  std::vector<glm::vec3> pixels_;
};

// The mean of several images of one view, each a pass of its own sub-pixel sample
// (docs/shading.md, "Anti-aliasing"): a box filter over the pixel. Adding the passes one
// by one (progressive refinement) gives the same bits as adding them all at once.
class Accumulation {
 public:
  // Starts over with `first` as the only pass.
  void reset(const Image& first);
  void add(const Image& pass);
  int passes() const { return passes_; }
  // The mean of the passes so far.
  const Image& mean() const { return mean_; }

 private:
  Image sum_, mean_;
  int passes_ = 0;
};

// `to` (of its own size) as `from` stretched over it, bilinearly: each pixel's centre
// mapped into `from`, its edges clamped. Rows in parallel.
void upsample_bilinear(const Image& from, Image& to);

// The largest |a - b| over all pixels and channels; infinity if the sizes differ.
float max_abs_diff(const Image& a, const Image& b);

enum class ExrPixel { Float, Half };

// One named channel of a multi-layer EXR: width*height floats read with `stride` floats
// between consecutive pixels.
struct ExrChannel {
  std::string name;  // conventional names: R G B, Z, P.X, N.X, objectId, or "layer.R"
  const float* data = nullptr;
  std::size_t stride = 1;
  ExrPixel pixel = ExrPixel::Float;
};

void write_exr(const std::string& path, const Image& image, ExrPixel pixel = ExrPixel::Float);
void write_exr_channels(const std::string& path, int width, int height, const std::vector<ExrChannel>& channels);
Image read_exr(const std::string& path);
// The channel names of an EXR file, in the file's (alphabetical) order.
std::vector<std::string> exr_channel_names(const std::string& path);

// sRGB-encoded 8-bit RGB, rows top to bottom.
struct Image8 {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;
};
Image8 to_srgb8(const Image& image);

// Linear to sRGB 8-bit, one channel value at a time, exactly as to_srgb8 rounds, but fast
// enough for every frame a window shows: the smallest value of each code (found once by
// bisection on to_srgb8 itself), and a table over a float's top 16 bits that starts the
// search one code short at most.
class SrgbEncoder {
 public:
  SrgbEncoder();

  std::uint8_t operator()(float v) const {
    if (!(v > 0.0f)) return 0;  // negative, zero, NaN
    if (v >= 1.0f) return 255;
    int code = table_[std::bit_cast<std::uint32_t>(v) >> 16];
    while (code < 255 && v >= threshold_[code + 1]) ++code;
    return static_cast<std::uint8_t>(code);
  }

 private:
  std::array<float, 256> threshold_{};
  std::array<std::uint8_t, (std::bit_cast<std::uint32_t>(1.0f) >> 16) + 1> table_{};
};
void write_png(const std::string& path, const Image& image);
void write_png(const std::string& path, const Image8& image);
Image8 read_png(const std::string& path);

enum class ImageFormat { Exr, Png };
// By extension: .exr or .png. Throws splitray::Error for any other: what a command line
// checks before any work.
ImageFormat image_format(const std::string& path);
// By extension: .exr or .png. Throws splitray::Error for any other.
void write_image(const std::string& path, const Image& image, ExrPixel exr_pixel = ExrPixel::Float);

}  // namespace splitray
