// Textures: images decoded once at load, with their mip chain, and how a material reads
// one (which texture coordinates, wrap modes, KHR_texture_transform). Sampling is
// trilinear in linear space, the level chosen by the ray's footprint (docs/shading.md,
// "Textures").
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace splitray {

// An 8-bit RGBA image and its mip levels, each half the size of the one before (at
// least 1 texel). Colour textures are stored sRGB-encoded and decoded when sampled; data
// textures (occlusion) are linear.
struct TextureImage {
  struct Level {
    int width = 0, height = 0;
    std::vector<std::uint8_t> rgba;  // rows from the top, 4 bytes a texel
  };
  std::string name;  // the file or image it came from, for messages
  bool srgb = true;
  std::vector<Level> levels;  // levels[0]: the image itself
};

enum class Wrap : std::uint8_t { Repeat, Clamp, Mirror };

// A material's use of a texture: none while image < 0.
struct TextureRef {
  int image = -1;    // index into SceneDesc::textures
  int texcoord = 0;  // which of the mesh's texture coordinate sets: 0 or 1
  Wrap wrap_s = Wrap::Repeat, wrap_t = Wrap::Repeat;
  // KHR_texture_transform: uv' = offset + R(rotation) * (scale * uv).
  glm::vec2 offset{0.0f}, scale{1.0f};
  float rotation = 0.0f;  // radians, counter-clockwise in uv

  bool present() const { return image >= 0; }
  bool operator==(const TextureRef&) const = default;
};

// The largest image side accepted; a texture decodes to at most this squared texels.
inline constexpr int kMaxTextureSide = 16384;

// Decodes a PNG or JPEG (what stb_image reads) and builds its mip chain. Throws
// splitray::Error naming `name` if the bytes are not an image it can decode.
std::shared_ptr<const TextureImage> decode_texture(std::span<const std::uint8_t> bytes, const std::string& name,
                                                   bool srgb);
// From 8-bit pixels already decoded (1 to 4 channels), e.g. by a glTF loader.
std::shared_ptr<const TextureImage> make_texture(int width, int height, int channels,
                                                 std::span<const std::uint8_t> pixels, const std::string& name,
                                                 bool srgb);

// A tangent-space normal map (as glTF's: red +u, green the image's up, 128 = 0) from a
// height map (its red channel, 0 to 1): the slope between neighbouring texels times
// `strength` (OBJ's -bm) tilts the normal, so a full-range step over one texel is 45 degrees.
// Wraps at the edges, as a repeating texture does.
std::shared_ptr<const TextureImage> normal_map_from_heights(const TextureImage& heights, float strength);

// The texture coordinates after the reference's transform.
glm::vec2 transform_uv(const TextureRef& ref, const glm::vec2& uv);
// The linear RGBA at `uv` (already transformed), filtered over `footprint` texels of
// level 0 (a width: 1 or less reads level 0 bilinearly).
glm::vec4 sample_texture(const TextureImage& image, const TextureRef& ref, const glm::vec2& uv, float footprint);

// The sRGB transfer function (IEC 61966-2-1), 8-bit to linear, as a table.
float srgb_to_linear(std::uint8_t v);

}  // namespace splitray
