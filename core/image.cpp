#include "core/image.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfStdIO.h>
#include <png.h>

#include "core/atomic_file.h"
#include "core/error.h"

namespace splitray {

void Accumulation::reset(const Image& first) {
  sum_ = first;
  mean_ = first;
  passes_ = 1;
}

void Accumulation::add(const Image& pass) {
  if (passes_ == 0) return reset(pass);
  if (pass.width() != sum_.width() || pass.height() != sum_.height())
    throw Error("a refinement pass of another size than the first");
  ++passes_;
  const float scale = 1.0f / static_cast<float>(passes_);
  auto& sum = sum_.pixels();
  auto& mean = mean_.pixels();
  const auto& add = pass.pixels();
  for (std::size_t i = 0; i < sum.size(); ++i) {
    sum[i] += add[i];
    mean[i] = sum[i] * scale;
  }
}

void upsample_bilinear(const Image& from, Image& to) {
  const int fw = from.width(), fh = from.height(), w = to.width(), h = to.height();
  if (fw <= 0 || fh <= 0 || w <= 0 || h <= 0) throw Error("upsample: an empty image");
  // Per column, once: the two source columns and the weight of the second.
  struct Tap {
    int x0, x1;
    float a;
  };
  std::vector<Tap> columns(static_cast<std::size_t>(w));
  const float sx = static_cast<float>(fw) / static_cast<float>(w), sy = static_cast<float>(fh) / static_cast<float>(h);
  for (int x = 0; x < w; ++x) {
    const float fx = std::clamp((static_cast<float>(x) + 0.5f) * sx - 0.5f, 0.0f, static_cast<float>(fw - 1));
    const int x0 = static_cast<int>(fx);
    columns[x] = {x0, std::min(x0 + 1, fw - 1), fx - static_cast<float>(x0)};
  }
  const glm::vec3* src = from.pixels().data();
  glm::vec3* dst = to.pixels().data();
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& rows) {
    for (int y = rows.begin(); y != rows.end(); ++y) {
      const float fy = std::clamp((static_cast<float>(y) + 0.5f) * sy - 0.5f, 0.0f, static_cast<float>(fh - 1));
      const int y0 = static_cast<int>(fy);
      const float ay = fy - static_cast<float>(y0);
      const glm::vec3* r0 = src + static_cast<std::size_t>(y0) * fw;
      const glm::vec3* r1 = src + static_cast<std::size_t>(std::min(y0 + 1, fh - 1)) * fw;
      glm::vec3* out = dst + static_cast<std::size_t>(y) * w;
      for (int x = 0; x < w; ++x) {
        const Tap& t = columns[x];
        const glm::vec3 top = r0[t.x0] + t.a * (r0[t.x1] - r0[t.x0]);
        const glm::vec3 bottom = r1[t.x0] + t.a * (r1[t.x1] - r1[t.x0]);
        out[x] = top + ay * (bottom - top);
      }
    }
  });
}

float max_abs_diff(const Image& a, const Image& b) {
  if (a.width() != b.width() || a.height() != b.height()) return std::numeric_limits<float>::infinity();
  float m = 0.0f;
  for (std::size_t i = 0; i < a.pixels().size(); ++i) {
    glm::vec3 d = glm::abs(a.pixels()[i] - b.pixels()[i]);
    m = std::max({m, d.x, d.y, d.z});
  }
  return m;
}

void write_exr_channels(const std::string& path, int width, int height, const std::vector<ExrChannel>& channels) {
  try {
    Imf::Header header(width, height);
    header.compression() = Imf::ZIP_COMPRESSION;
    Imf::FrameBuffer fb;
    // Half channels need half data: convert into buffers that live until the write ends.
    std::vector<std::vector<half>> halves;
    halves.reserve(channels.size());
    for (const ExrChannel& c : channels) {
      if (c.pixel == ExrPixel::Float) {
        header.channels().insert(c.name, Imf::Channel(Imf::FLOAT));
        fb.insert(c.name, Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(const_cast<float*>(c.data)),
                                     sizeof(float) * c.stride, sizeof(float) * c.stride * width));
      } else {
        auto& h = halves.emplace_back(static_cast<std::size_t>(width) * height);
        for (std::size_t i = 0; i < h.size(); ++i) h[i] = half(c.data[i * c.stride]);
        header.channels().insert(c.name, Imf::Channel(Imf::HALF));
        fb.insert(c.name, Imf::Slice(Imf::HALF, reinterpret_cast<char*>(h.data()), sizeof(half), sizeof(half) * width));
      }
    }
    // Composed in memory, then written whole: OpenEXR's own file stream may lose a failed
    // last flush in its destructor and leave a truncated file that looks written.
    Imf::StdOSStream stream;
    {
      Imf::OutputFile file(stream, header);
      file.setFrameBuffer(fb);
      file.writePixels(height);
    }
    write_file_atomically(path, stream.str());
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(path + ": cannot write EXR: " + e.what());
  }
}

void write_exr(const std::string& path, const Image& image, ExrPixel pixel) {
  const float* base = &image.pixels().data()->x;
  write_exr_channels(path, image.width(), image.height(),
                     {{"R", base + 0, 3, pixel}, {"G", base + 1, 3, pixel}, {"B", base + 2, 3, pixel}});
}

Image read_exr(const std::string& path) {
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i dw = file.header().dataWindow();
    const int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
    for (const char* name : {"R", "G", "B"})
      if (!file.header().channels().findChannel(name)) throw Error(path + ": EXR has no channel '" + name + "'");
    Image image(w, h);
    float* base = &image.pixels().data()->x;
    // The slice origin is shifted so that pixel (min.x, min.y) lands at index 0.
    char* origin = reinterpret_cast<char*>(base) -
                   (static_cast<std::ptrdiff_t>(dw.min.x) + static_cast<std::ptrdiff_t>(dw.min.y) * w) * 3 *
                       static_cast<std::ptrdiff_t>(sizeof(float));
    Imf::FrameBuffer fb;
    for (int c = 0; c < 3; ++c)
      fb.insert(std::string(1, "RGB"[c]), Imf::Slice(Imf::FLOAT, origin + c * sizeof(float), 3 * sizeof(float),
                                                      3 * sizeof(float) * w));
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    return image;
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(path + ": cannot read EXR: " + e.what());
  }
}

std::vector<std::string> exr_channel_names(const std::string& path) {
  try {
    Imf::InputFile file(path.c_str());
    std::vector<std::string> names;
    for (auto it = file.header().channels().begin(); it != file.header().channels().end(); ++it)
      names.emplace_back(it.name());
    return names;
  } catch (const std::exception& e) {
    throw Error(path + ": cannot read EXR: " + e.what());
  }
}

namespace {

std::uint8_t encode_srgb(float linear) {
  float c = std::clamp(std::isfinite(linear) ? linear : 0.0f, 0.0f, 1.0f);
  float s = c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
  return static_cast<std::uint8_t>(std::lround(s * 255.0f));
}

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

}  // namespace

Image8 to_srgb8(const Image& image) {
  Image8 out{image.width(), image.height(), {}};
  out.rgb.reserve(image.pixels().size() * 3);
  for (const glm::vec3& p : image.pixels()) {
    out.rgb.push_back(encode_srgb(p.x));
    out.rgb.push_back(encode_srgb(p.y));
    out.rgb.push_back(encode_srgb(p.z));
  }
  return out;
}

void write_png(const std::string& path, const Image8& image) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    throw Error(path + ": cannot initialise the PNG writer");
  }
  // Encoded in memory, then written whole (see write_exr_channels).
  std::vector<std::uint8_t> bytes;
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    throw Error(path + ": cannot write PNG");
  }
  png_set_write_fn(
      png, &bytes,
      [](png_structp p, png_bytep data, png_size_t n) {
        auto* out = static_cast<std::vector<std::uint8_t>*>(png_get_io_ptr(p));
        out->insert(out->end(), data, data + n);
      },
      [](png_structp) {});
  png_set_IHDR(png, info, image.width, image.height, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_sRGB_gAMA_and_cHRM(png, info, PNG_sRGB_INTENT_PERCEPTUAL);
  png_write_info(png, info);
  for (int y = 0; y < image.height; ++y)
    png_write_row(png, const_cast<png_bytep>(&image.rgb[static_cast<std::size_t>(y) * image.width * 3]));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  write_file_atomically(path, bytes);
}

SrgbEncoder::SrgbEncoder() {
  auto code_of = [](float v) { return to_srgb8(Image(1, 1, glm::vec3(v))).rgb[0]; };
  // Non-negative floats order as their bit patterns do.
  threshold_[0] = 0.0f;
  for (int k = 1; k < 256; ++k) {
    std::uint32_t lo = 0, hi = std::bit_cast<std::uint32_t>(1.0f);
    while (lo < hi) {
      const std::uint32_t mid = lo + (hi - lo) / 2;
      if (code_of(std::bit_cast<float>(mid)) >= k)
        hi = mid;
      else
        lo = mid + 1;
    }
    threshold_[k] = std::bit_cast<float>(lo);
  }
  // Each bucket starts at the code of its smallest value.
  for (std::uint32_t i = 0; i < table_.size(); ++i) {
    const float v = std::bit_cast<float>(i << 16);
    int code = 0;
    while (code < 255 && v >= threshold_[code + 1]) ++code;
    table_[i] = static_cast<std::uint8_t>(code);
  }
}

void write_png(const std::string& path, const Image& image) { write_png(path, to_srgb8(image)); }

Image8 read_png(const std::string& path) {
  std::unique_ptr<std::FILE, FileCloser> f(std::fopen(path.c_str(), "rb"));
  if (!f) throw Error(path + ": cannot open");
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!info) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    throw Error(path + ": cannot initialise the PNG reader");
  }
  Image8 out;
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    throw Error(path + ": not a readable PNG");
  }
  png_init_io(png, f.get());
  png_read_info(png, info);
  png_set_strip_16(png);
  png_set_palette_to_rgb(png);
  png_set_gray_to_rgb(png);
  png_set_strip_alpha(png);
  png_read_update_info(png, info);
  out.width = static_cast<int>(png_get_image_width(png, info));
  out.height = static_cast<int>(png_get_image_height(png, info));
  out.rgb.resize(static_cast<std::size_t>(out.width) * out.height * 3);
  for (int y = 0; y < out.height; ++y) png_read_row(png, &out.rgb[static_cast<std::size_t>(y) * out.width * 3], nullptr);
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return out;
}

ImageFormat image_format(const std::string& path) {
  auto ends_with = [&](const char* ext) {
    std::string e(ext);
    if (path.size() < e.size()) return false;
    std::string tail = path.substr(path.size() - e.size());
    std::transform(tail.begin(), tail.end(), tail.begin(), [](unsigned char c) { return std::tolower(c); });
    return tail == e;
  };
  if (ends_with(".exr")) return ImageFormat::Exr;
  if (ends_with(".png")) return ImageFormat::Png;
  throw Error(path + ": unknown image format (expected .exr or .png)");
}

void write_image(const std::string& path, const Image& image, ExrPixel exr_pixel) {
  if (image_format(path) == ImageFormat::Exr)
    write_exr(path, image, exr_pixel);
  else
    write_png(path, image);
}

}  // namespace splitray
