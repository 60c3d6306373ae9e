#include "core/texture.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <utility>

#include <stb_image.h>

#include "core/error.h"

namespace splitray {

namespace {

// The sRGB decode of each 8-bit value, made once at start-up (no guard on each read).
const std::array<float, 256> kSrgb = [] {
  std::array<float, 256> t{};
  for (int i = 0; i < 256; ++i) {
    const double c = i / 255.0;
    t[static_cast<std::size_t>(i)] = static_cast<float>(c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4));
  }
  return t;
}();

std::uint8_t linear_to_srgb8(float v) {
  v = std::clamp(v, 0.0f, 1.0f);
  const float s = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
  return static_cast<std::uint8_t>(std::lround(std::clamp(s, 0.0f, 1.0f) * 255.0f));
}

// Each level from the one above: the mean of (up to) 2x2 texels, in linear space.
void build_mips(TextureImage& t) {
  while (t.levels.back().width > 1 || t.levels.back().height > 1) {
    const TextureImage::Level& up = t.levels.back();
    TextureImage::Level down;
    down.width = std::max(1, up.width / 2);
    down.height = std::max(1, up.height / 2);
    down.rgba.resize(static_cast<std::size_t>(down.width) * down.height * 4);
    for (int y = 0; y < down.height; ++y)
      for (int x = 0; x < down.width; ++x)
        for (int c = 0; c < 4; ++c) {
          float sum = 0.0f;
          int n = 0;
          for (int dy = 0; dy < 2; ++dy)
            for (int dx = 0; dx < 2; ++dx) {
              const int sx = std::min(2 * x + dx, up.width - 1), sy = std::min(2 * y + dy, up.height - 1);
              const std::uint8_t v = up.rgba[(static_cast<std::size_t>(sy) * up.width + sx) * 4 + c];
              sum += t.srgb && c < 3 ? kSrgb[v] : static_cast<float>(v) / 255.0f;
              ++n;
            }
          const float mean = sum / static_cast<float>(n);
          down.rgba[(static_cast<std::size_t>(y) * down.width + x) * 4 + c] =
              t.srgb && c < 3 ? linear_to_srgb8(mean)
                              : static_cast<std::uint8_t>(std::lround(std::clamp(mean, 0.0f, 1.0f) * 255.0f));
        }
    t.levels.push_back(std::move(down));
  }
}

// stb_image's reason for a failure, where its build keeps them.
std::string reason() {
  const char* r = stbi_failure_reason();
  return r && *r ? std::string(" (") + r + ")" : std::string();
}

int wrap(int i, int n, Wrap mode) {
  switch (mode) {
    case Wrap::Clamp: return std::clamp(i, 0, n - 1);
    case Wrap::Mirror: {
      const int period = 2 * n;
      int m = i % period;
      if (m < 0) m += period;
      return m < n ? m : period - 1 - m;
    }
    case Wrap::Repeat: break;
  }
  int m = i % n;
  return m < 0 ? m + n : m;
}

// The texels i and i + 1 after wrapping: one division for both (a texture is read 8 times
// a hit, trilinearly).
std::pair<int, int> wrap_pair(int i, int n, Wrap mode) {
  if (mode == Wrap::Repeat) {
    const int a = (n & (n - 1)) == 0 ? i & (n - 1) : wrap(i, n, mode);
    return {a, a + 1 == n ? 0 : a + 1};
  }
  return {wrap(i, n, mode), wrap(i + 1, n, mode)};
}

inline glm::vec4 texel(const TextureImage& t, const TextureImage::Level& l, int x, int y) {
  const std::uint8_t* p = &l.rgba[(static_cast<std::size_t>(y) * static_cast<std::size_t>(l.width) + static_cast<std::size_t>(x)) * 4];
  if (t.srgb) return {kSrgb[p[0]], kSrgb[p[1]], kSrgb[p[2]], static_cast<float>(p[3]) * (1.0f / 255.0f)};
  return glm::vec4(p[0], p[1], p[2], p[3]) * (1.0f / 255.0f);
}

glm::vec4 bilinear(const TextureImage& t, const TextureRef& ref, int level, const glm::vec2& uv) {
  const TextureImage::Level& l = t.levels[static_cast<std::size_t>(level)];
  // Texel centres at half-integers; uv (0, 0) is the image's upper left corner (glTF).
  const float fx = uv.x * static_cast<float>(l.width) - 0.5f, fy = uv.y * static_cast<float>(l.height) - 0.5f;
  // Far outside [0, 1] the floats lose the texel: keep the coordinates in a sane range.
  if (!(std::abs(fx) < 1e8f && std::abs(fy) < 1e8f)) return texel(t, l, 0, 0);
  const float x0f = std::floor(fx), y0f = std::floor(fy);
  const float ax = fx - x0f, ay = fy - y0f;
  const auto [xa, xb] = wrap_pair(static_cast<int>(x0f), l.width, ref.wrap_s);
  const auto [ya, yb] = wrap_pair(static_cast<int>(y0f), l.height, ref.wrap_t);
  const glm::vec4 top = glm::mix(texel(t, l, xa, ya), texel(t, l, xb, ya), ax);
  const glm::vec4 bottom = glm::mix(texel(t, l, xa, yb), texel(t, l, xb, yb), ax);
  return glm::mix(top, bottom, ay);
}

}  // namespace

float srgb_to_linear(std::uint8_t v) { return kSrgb[v]; }

std::shared_ptr<const TextureImage> make_texture(int width, int height, int channels,
                                                 std::span<const std::uint8_t> pixels, const std::string& name,
                                                 bool srgb) {
  if (width <= 0 || height <= 0 || width > kMaxTextureSide || height > kMaxTextureSide)
    throw Error(name + ": image of " + std::to_string(width) + "x" + std::to_string(height) +
                " texels (at most " + std::to_string(kMaxTextureSide) + " a side)");
  if (channels < 1 || channels > 4) throw Error(name + ": image with " + std::to_string(channels) + " channels");
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  if (pixels.size() != n * static_cast<std::size_t>(channels)) throw Error(name + ": image data of the wrong size");
  auto t = std::make_shared<TextureImage>();
  t->name = name;
  t->srgb = srgb;
  TextureImage::Level l0{width, height, std::vector<std::uint8_t>(n * 4)};
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t* s = &pixels[i * static_cast<std::size_t>(channels)];
    std::uint8_t* d = &l0.rgba[i * 4];
    // Grey, grey + alpha, RGB, RGBA, as PNG and JPEG have them.
    d[0] = s[0];
    d[1] = channels >= 3 ? s[1] : s[0];
    d[2] = channels >= 3 ? s[2] : s[0];
    d[3] = channels == 2 ? s[1] : channels == 4 ? s[3] : 255;
  }
  t->levels.push_back(std::move(l0));
  build_mips(*t);
  return t;
}

std::shared_ptr<const TextureImage> decode_texture(std::span<const std::uint8_t> bytes, const std::string& name,
                                                   bool srgb) {
  if (bytes.empty() || bytes.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    throw Error(name + ": not an image (" + std::to_string(bytes.size()) + " bytes)");
  const int len = static_cast<int>(bytes.size());
  int w = 0, h = 0, n = 0;
  // The declared size first: a small file may claim a huge image. stb_image refuses a
  // header it finds too large without saying its size: a PNG's is read from its IHDR.
  if (!stbi_info_from_memory(bytes.data(), len, &w, &h, &n)) {
    static constexpr std::uint8_t kPng[] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    auto be32 = [&](std::size_t at) {
      return (std::uint32_t{bytes[at]} << 24) | (std::uint32_t{bytes[at + 1]} << 16) |
             (std::uint32_t{bytes[at + 2]} << 8) | std::uint32_t{bytes[at + 3]};
    };
    if (bytes.size() >= 24 && std::equal(std::begin(kPng), std::end(kPng), bytes.begin()) &&
        std::memcmp(bytes.data() + 12, "IHDR", 4) == 0 &&
        (be32(16) > static_cast<std::uint32_t>(kMaxTextureSide) || be32(20) > static_cast<std::uint32_t>(kMaxTextureSide)))
      throw Error(name + ": image of " + std::to_string(be32(16)) + "x" + std::to_string(be32(20)) +
                  " texels (at most " + std::to_string(kMaxTextureSide) + " a side)");
    throw Error(name + ": not a PNG or JPEG image stb_image can read" + reason());
  }
  if (w <= 0 || h <= 0 || w > kMaxTextureSide || h > kMaxTextureSide)
    throw Error(name + ": image of " + std::to_string(w) + "x" + std::to_string(h) + " texels (at most " +
                std::to_string(kMaxTextureSide) + " a side)");
  std::unique_ptr<stbi_uc, void (*)(void*)> pixels(stbi_load_from_memory(bytes.data(), len, &w, &h, &n, 4),
                                                   stbi_image_free);
  if (!pixels) throw Error(name + ": cannot decode the image, truncated or corrupt" + reason());
  return make_texture(w, h, 4, {pixels.get(), static_cast<std::size_t>(w) * h * 4}, name, srgb);
}

std::shared_ptr<const TextureImage> normal_map_from_heights(const TextureImage& heights, float strength) {
  const TextureImage::Level& l = heights.levels.at(0);
  const int w = l.width, h = l.height;
  auto height = [&](int x, int y) {
    const std::uint8_t v = l.rgba[4 * (static_cast<std::size_t>((y + h) % h) * w + static_cast<std::size_t>((x + w) % w))];
    return (heights.srgb ? srgb_to_linear(v) : static_cast<float>(v) / 255.0f);
  };
  std::vector<std::uint8_t> rgb(static_cast<std::size_t>(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      // Rows run down the image; the map's green points up it.
      const float dx = 0.5f * (height(x + 1, y) - height(x - 1, y));
      const float dup = 0.5f * (height(x, y - 1) - height(x, y + 1));
      const glm::vec3 n = glm::normalize(glm::vec3(-strength * dx, -strength * dup, 1.0f));
      std::uint8_t* d = &rgb[3 * (static_cast<std::size_t>(y) * w + x)];
      for (int k = 0; k < 3; ++k) d[k] = static_cast<std::uint8_t>(std::lround(127.5f * (n[k] + 1.0f)));
    }
  return make_texture(w, h, 3, rgb, heights.name + " (as a normal map)", false);
}

glm::vec2 transform_uv(const TextureRef& ref, const glm::vec2& uv) {
  const glm::vec2 s = ref.scale * uv;
  if (ref.rotation == 0.0f) return ref.offset + s;
  const float c = std::cos(ref.rotation), n = std::sin(ref.rotation);
  // As KHR_texture_transform writes it: rotation about the origin, counter-clockwise.
  return ref.offset + glm::vec2(c * s.x + n * s.y, -n * s.x + c * s.y);
}

glm::vec4 sample_texture(const TextureImage& image, const TextureRef& ref, const glm::vec2& uv, float footprint) {
  const int last = static_cast<int>(image.levels.size()) - 1;
  const float lod = footprint > 1.0f ? std::min(std::log2(footprint), static_cast<float>(last)) : 0.0f;
  const int l0 = static_cast<int>(lod);
  const float a = lod - static_cast<float>(l0);
  const glm::vec4 c0 = bilinear(image, ref, l0, uv);
  if (a == 0.0f || l0 >= last) return c0;
  return glm::mix(c0, bilinear(image, ref, l0 + 1, uv), a);
}

}  // namespace splitray
