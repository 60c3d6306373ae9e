// Textures: decoding, sRGB, wrap modes, KHR_texture_transform, mip levels, texels landing
// where the texture coordinates say, and files that carry them (glTF and OBJ/MTL).
#include <cmath>
#include <cstring>
#include <filesystem>
#include <sys/stat.h>
#include <numbers>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/camera.h"
#include "core/error.h"
#include "core/image.h"
#include "core/scene.h"
#include "core/scene_builders.h"
#include "core/scene_io.h"
#include "core/shading.h"
#include "tests/test_util.h"
#include "core/texture.h"
#include "core/tracer.h"

namespace splitray {
namespace {

using json = nlohmann::json;

// `n` texels in a row, linear (not sRGB), each one grey level.
std::shared_ptr<const TextureImage> row_texture(std::initializer_list<std::uint8_t> greys, bool srgb = false) {
  return make_texture(static_cast<int>(greys.size()), 1, 1, {greys.begin(), greys.size()}, "row", srgb);
}

float grey_at(const TextureImage& t, const TextureRef& ref, float u, float v = 0.5f) {
  return sample_texture(t, ref, {u, v}, 0.0f).r;
}

TEST(Texture, SrgbDecodesAsTheStandardSays) {
  EXPECT_EQ(srgb_to_linear(0), 0.0f);
  EXPECT_FLOAT_EQ(srgb_to_linear(255), 1.0f);
  EXPECT_NEAR(srgb_to_linear(188), 0.50289f, 1e-4f);  // sRGB 188 is about half the light
  EXPECT_NEAR(srgb_to_linear(10), 10.0f / 255.0f / 12.92f, 1e-6f);  // the linear toe
  const auto t = row_texture({188}, true);
  EXPECT_NEAR(grey_at(*t, {}, 0.5f), 0.50289f, 1e-4f);
  EXPECT_NEAR(grey_at(*row_texture({188}, false), {}, 0.5f), 188.0f / 255.0f, 1e-6f);
}

TEST(Texture, WrapModesRepeatClampAndMirror) {
  const auto t = row_texture({0, 85, 170, 255});
  auto at = [&](Wrap w, float u) {
    TextureRef r;
    r.wrap_s = w;
    return std::lround(grey_at(*t, r, u) * 255.0f);
  };
  // Texel centres at u = 0.125, 0.375, ...: one period on, and one before.
  EXPECT_EQ(at(Wrap::Repeat, 1.125f), 0);
  EXPECT_EQ(at(Wrap::Repeat, -0.125f), 255);
  EXPECT_EQ(at(Wrap::Clamp, 1.125f), 255);
  EXPECT_EQ(at(Wrap::Clamp, -0.625f), 0);
  EXPECT_EQ(at(Wrap::Mirror, 1.125f), 255);  // the mirror image: texel 3 first
  EXPECT_EQ(at(Wrap::Mirror, 1.375f), 170);
  EXPECT_EQ(at(Wrap::Mirror, -0.125f), 0);
  // Between two texel centres: the mean (bilinear).
  EXPECT_EQ(at(Wrap::Clamp, 0.25f), 43);
}

TEST(Texture, TransformOffsetRotationScale) {
  TextureRef r;
  r.offset = {0.5f, 0.0f};
  r.scale = {2.0f, 3.0f};
  r.rotation = std::numbers::pi_v<float> / 2.0f;
  // KHR_texture_transform: T * R * S; R turns (x, y) into (x cos + y sin, -x sin + y cos).
  const glm::vec2 got = transform_uv(r, {1.0f, 1.0f});
  EXPECT_NEAR(got.x, 0.5f + 3.0f, 1e-5f);
  EXPECT_NEAR(got.y, -2.0f, 1e-5f);
  EXPECT_EQ(transform_uv(TextureRef{}, {0.25f, 0.75f}), glm::vec2(0.25f, 0.75f));
}

TEST(Texture, MipLevelsAverageInLinearLight) {
  // Black and white texels, sRGB: a level down is half the light, which sRGB writes as 188.
  const std::uint8_t bw[] = {0, 255, 255, 0};
  const auto t = make_texture(2, 2, 1, bw, "bw", true);
  ASSERT_EQ(t->levels.size(), 2u);
  EXPECT_EQ(t->levels[1].rgba[0], 188);
  EXPECT_NEAR(sample_texture(*t, {}, {0.5f, 0.5f}, 2.0f).r, 0.5f, 0.01f);  // footprint 2 texels: level 1
  EXPECT_NEAR(sample_texture(*t, {}, {0.25f, 0.25f}, 0.5f).r, 0.0f, 1e-6f);  // level 0, a texel centre
}

TEST(Texture, BrokenImagesAreRefusedInOneLine) {
  const std::uint8_t junk[] = {0x89, 'P', 'N', 'G', 0, 1, 2, 3};
  try {
    decode_texture(junk, "junk.png", true);
    ADD_FAILURE() << "decoded junk";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("junk.png"), std::string::npos) << e.what();
  }
  // A PNG header of 60000x60000 (stb_image refuses it as "too large" without its size).
  std::vector<std::uint8_t> huge = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 0, 0, 0, 13, 'I', 'H', 'D', 'R'};
  for (int i = 0; i < 2; ++i) huge.insert(huge.end(), {0x00, 0x00, 0xEA, 0x60});  // 60000, big-endian
  huge.insert(huge.end(), {8, 6, 0, 0, 0, 0, 0, 0, 0});
  try {
    decode_texture(huge, "huge.png", true);
    ADD_FAILURE() << "decoded a 60000x60000 header";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("60000x60000 texels (at most 16384 a side)"), std::string::npos) << e.what();
  }
}

// A unit quad facing +Z that fills a 45-degree camera's view exactly, uv (0, 0) at its upper
// left; its material emits the texture (no light), so each pixel shows the texel.
SceneDesc texture_card(std::shared_ptr<const TextureImage> tex, TextureRef ref) {
  SceneDesc s;
  Material m{.name = "card", .diffuse = glm::vec3(0.0f), .emission = glm::vec3(1.0f)};
  ref.image = 0;
  m.emissive_texture = ref;
  s.textures.push_back(std::move(tex));
  const MaterialId id = s.add_material(m);
  Mesh mesh;
  mesh.positions = {{-1, 1, 0}, {1, 1, 0}, {1, -1, 0}, {-1, -1, 0}};
  mesh.uv0 = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  mesh.indices = {0, 3, 2, 0, 2, 1};
  mesh.materials = {id, id};
  add_object(s, "card", std::move(mesh));
  s.camera = {.eye = {0, 0, 1.0f / std::tan(glm::radians(22.5f))}, .target = {0, 0, 0}, .up = {0, 1, 0}, .fov_deg = 45};
  s.ambient = glm::vec3(0.0f);
  return s;
}

// An 8x8 checker: red where (x + y) is even, blue elsewhere.
std::shared_ptr<const TextureImage> checker(int n) {
  std::vector<std::uint8_t> rgb;
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const bool red = (x + y) % 2 == 0;
      rgb.insert(rgb.end(), {static_cast<std::uint8_t>(red ? 255 : 0), 0, static_cast<std::uint8_t>(red ? 0 : 255)});
    }
  return make_texture(n, n, 3, rgb, "checker", true);
}

// Mostly the one texel: bilinear filtering takes a share of the neighbours near an edge.
bool reddish(const glm::vec3& c) { return c.r > c.b + 0.4f; }
bool bluish(const glm::vec3& c) { return c.b > c.r + 0.4f; }

TEST(Texture, TexelsLandWhereTheCoordinatesSay) {
  constexpr int kSize = 64, kCell = kSize / 8;
  Scene scene(texture_card(checker(8), {}));
  const Image img = Tracer(scene, 0).render(scene.camera(), kSize, kSize);
  // The middle of each texel's 8x8 pixels shows that texel (the border pixels blend).
  for (int ty = 0; ty < 8; ++ty)
    for (int tx = 0; tx < 8; ++tx) {
      const glm::vec3 c = img.at(tx * kCell + kCell / 2, ty * kCell + kCell / 2);
      EXPECT_TRUE((tx + ty) % 2 == 0 ? reddish(c) : bluish(c)) << "texel " << tx << "," << ty;
    }

  // Offset by one texel and scaled by two: pixel texel (x, y) shows texel (2x + 1, 2y) mod 8.
  TextureRef moved;
  moved.offset = {0.125f, 0.0f};
  moved.scale = {2.0f, 2.0f};
  Scene shifted(texture_card(checker(8), moved));
  const Image img2 = Tracer(shifted, 0).render(shifted.camera(), kSize, kSize);
  for (int py : {5, 21, 37, 53})
    for (int px : {5, 21, 37, 53}) {
      const float u = (px + 0.5f) / kSize, v = (py + 0.5f) / kSize;
      const int tx = static_cast<int>(std::floor((0.125f + 2.0f * u) * 8.0f)) % 8;
      const int ty = static_cast<int>(std::floor(2.0f * v * 8.0f)) % 8;
      const glm::vec3 c = img2.at(px, py);
      EXPECT_TRUE((tx + ty) % 2 == 0 ? reddish(c) : bluish(c)) << "pixel " << px << "," << py;
    }
}

// The card's surface where a ray straight down -Z meets it.
SurfaceHit card_hit(const Scene& scene) {
  Ray ray;
  ray.org = {0.1f, 0.2f, 3.0f};
  ray.dir = {0, 0, -1};
  const auto hit = intersect(scene.all().handle(), ray);
  if (!hit) throw Error("the ray missed the card");
  return surface_hit(scene, ray, *hit);
}

TEST(Texture, NormalMapsBendTheShadingNormalInTangentSpace) {
  // The card's u runs along +X and its v down the image, along -Y: a map's +x bends the
  // normal towards +X, its +y (green, up) towards +Y.
  struct Case {
    glm::vec3 tangent_space, world;
  };
  for (const Case c : {Case{{0.6f, 0.0f, 0.8f}, {0.6f, 0.0f, 0.8f}}, Case{{0.0f, 0.6f, 0.8f}, {0.0f, 0.6f, 0.8f}},
                       Case{{0.0f, 0.0f, 1.0f}, {0.0f, 0.0f, 1.0f}}}) {
    std::uint8_t texel[3];
    for (int k = 0; k < 3; ++k) texel[k] = static_cast<std::uint8_t>(std::lround((c.tangent_space[k] * 0.5f + 0.5f) * 255.0f));
    SceneDesc desc = texture_card(checker(8), {});
    desc.textures.push_back(make_texture(1, 1, 3, texel, "normal", false));
    desc.materials[0].normal_texture.image = 1;
    Scene scene(desc);
    const SurfaceHit s = card_hit(scene);
    EXPECT_NEAR(s.normal.x, c.world.x, 0.01f);
    EXPECT_NEAR(s.normal.y, c.world.y, 0.01f);
    EXPECT_NEAR(s.normal.z, c.world.z, 0.01f);
    EXPECT_EQ(s.geom_normal, glm::vec3(0, 0, 1));
  }
}

TEST(Texture, MetallicRoughnessTexturesMapTheFactorsAnewAtEachHit) {
  // Factors metallic 1, roughness 1; the texel's blue scales metallic, its green roughness.
  struct Case {
    std::uint8_t green, blue;
    float metal, rough;
  };
  const glm::vec3 base(0.8f, 0.2f, 0.1f);
  for (const Case c : {Case{0, 0, 0.0f, 0.0f}, Case{0, 255, 1.0f, 0.0f}, Case{255, 255, 1.0f, 1.0f}}) {
    SceneDesc desc = texture_card(checker(8), {});
    const std::uint8_t texel[3] = {0, c.green, c.blue};
    desc.textures.push_back(make_texture(1, 1, 3, texel, "mr", false));
    Material& m = desc.materials[0];
    m.pbr = PbrFactors{base, 1.0f, 1.0f, 0.0f};
    m.metal_rough_texture.image = 1;
    Scene scene(desc);
    const Surface f = surface_of(scene, card_hit(scene));
    const glm::vec3 f0 = glm::mix(glm::vec3(0.04f), base, c.metal);
    EXPECT_NEAR(glm::length(f.diffuse - base * (1.0f - c.metal)), 0.0f, 1e-5f);
    EXPECT_NEAR(glm::length(f.specular - f0 * (1.0f - c.rough)), 0.0f, 1e-5f);
    EXPECT_NEAR(glm::length(f.reflectance - (c.rough < 0.1f ? f0 * c.metal : glm::vec3(0.0f))), 0.0f, 1e-5f);
  }
}

TEST(Texture, AlphaMaskedCellsLetRaysThrough) {
  // A card cut out on a 2x2 checker, in front of a second card: rays through a cut cell
  // hit the one behind, shadow rays pass too.
  SceneDesc desc = texture_card(checker(8), {});
  const std::uint8_t ga[] = {255, 255, 255, 0, 255, 0, 255, 255};  // grey + alpha, 2x2
  desc.textures.push_back(make_texture(2, 2, 2, ga, "mask", false));
  desc.materials[0].alpha_mode = AlphaMode::Mask;
  desc.materials[0].base_color_texture = {.image = 1, .wrap_s = Wrap::Clamp, .wrap_t = Wrap::Clamp};
  Mesh back = box_mesh({-2, -2, -3}, {2, 2, -2.9f}, 0);
  add_object(desc, "back", std::move(back));
  desc.materials.push_back(Material{.name = "opaque"});
  for (MaterialId& m : desc.objects[1].mesh.materials) m = 1;
  Scene scene(desc);
  auto first_hit = [&](float x, float y) {
    Ray ray;
    ray.org = {x, y, 3.0f};
    ray.dir = {0, 0, -1};
    const auto hit = intersect(scene.all().handle(), ray);
    return hit ? static_cast<int>(hit->object) : -1;
  };
  EXPECT_EQ(first_hit(-0.5f, 0.5f), 0);   // upper left cell: alpha 1
  EXPECT_EQ(first_hit(0.5f, 0.5f), 1);    // upper right: cut out, the card behind
  EXPECT_EQ(first_hit(-0.5f, -0.5f), 1);  // lower left: cut out
  EXPECT_EQ(first_hit(0.5f, -0.5f), 0);
  Ray shadow;
  shadow.org = {0.5f, 0.5f, -1.0f};
  shadow.dir = {0, 0, 1};
  EXPECT_FALSE(occluded(scene.all().handle(), shadow));
  shadow.org = {-0.5f, 0.5f, -1.0f};
  EXPECT_TRUE(occluded(scene.all().handle(), shadow));
}

TEST(Texture, ABlendedCardCoversItsAlphaAndPassesTheRestStraightOn) {
  // An emissive checker card covering a quarter of the light, before a green card.
  SceneDesc desc = texture_card(checker(8), {});
  desc.materials[0].alpha_mode = AlphaMode::Blend;
  desc.materials[0].alpha = 0.25f;
  desc.materials[0].ior = 1.8f;  // not used: a blended surface does not bend light
  add_object(desc, "back", box_mesh({-4, -4, -3}, {4, 4, -2.9f}, 0));
  const MaterialId green = desc.add_material(Material{.name = "green", .diffuse = glm::vec3(0.0f),
                                                      .emission = {0, 1, 0}});
  for (MaterialId& m : desc.objects[1].mesh.materials) m = green;
  Scene scene(desc);
  const Image img = Tracer(scene, 1).render(scene.camera(), 64, 64);
  // Bilinear filtering mixes red and blue near a texel's edge; their sum is the card's.
  for (const glm::vec3& c : {img.at(4, 4), img.at(12, 4)}) {
    EXPECT_NEAR(c.r + c.b, 0.25f, 1e-4f);
    EXPECT_NEAR(c.g, 0.75f, 1e-4f);
  }
  EXPECT_GT(img.at(4, 4).r, img.at(4, 4).b);
  // At depth 0 no child ray is traced: the card's own share alone.
  EXPECT_NEAR(Tracer(scene, 0).render(scene.camera(), 64, 64).at(4, 4).g, 0.0f, 1e-6f);
  // An oblique ray goes on in its own direction, from the far side.
  const glm::vec3 d = glm::normalize(glm::vec3(0.3f, -0.2f, -1.0f));
  Ray ray{.org = glm::vec3(0.1f, 0.2f, 0.0f) - 3.0f * d, .dir = d};
  const auto hit = intersect(scene.all().handle(), ray);
  ASSERT_TRUE(hit);
  const LocalShading s = shade_local(scene, surface_hit(scene, ray, *hit), d);
  EXPECT_NEAR(glm::length(s.refracted.dir - d), 0.0f, 1e-6f);
  EXPECT_NEAR(s.refract_weight.g, 0.75f, 1e-6f);
  EXPECT_FALSE(has_weight(s.reflect_weight));
}

TEST(Texture, HeightMapsBecomeNormalMaps) {
  // A ramp rising along +x by a quarter of the range a texel: the normal leans towards -x
  // by atan(0.25 * bm); along y nothing changes.
  std::vector<std::uint8_t> ramp;
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 8; ++x) ramp.push_back(static_cast<std::uint8_t>(std::min(255, 64 * x)));
  const auto heights = make_texture(8, 4, 1, ramp, "ramp", false);
  for (float bm : {1.0f, 2.0f}) {
    const auto normals = normal_map_from_heights(*heights, bm);
    const glm::vec4 n = sample_texture(*normals, {}, {2.5f / 8.0f, 0.5f}, 0.0f) * 2.0f - 1.0f;
    const float slope = 64.0f / 255.0f * bm;
    EXPECT_NEAR(n.x, -slope / std::sqrt(1.0f + slope * slope), 0.01f) << bm;
    EXPECT_NEAR(n.y, 0.0f, 0.01f) << bm;
    EXPECT_NEAR(n.z, 1.0f / std::sqrt(1.0f + slope * slope), 0.01f) << bm;
  }
}

TEST(Texture, FarAwayTheMipLevelsTakeTheMean) {
  // Seen from far, a 256-texel checker covers a few pixels: the mean of red and blue.
  constexpr int kSize = 16;
  SceneDesc desc = texture_card(checker(256), {});
  Scene scene(desc);
  const Image img = Tracer(scene, 0).render(scene.camera(), kSize, kSize);
  const glm::vec3 c = img.at(8, 8);
  EXPECT_NEAR(c.r, 0.5f, 0.05f);
  EXPECT_NEAR(c.b, 0.5f, 0.05f);
}

// --------------------------------------------------------------------------------------
// Files

// A square of TEXCOORD_0 with a base colour texture `image` (a uri), sampler and transform.
// A card's positions (48 bytes), uvs (32) and indices (12), one after the other.
constexpr std::size_t kCardPositions = 48, kCardUvs = 32, kCardIndices = 12;
std::vector<unsigned char> card_bin() {
  const float pos[] = {-1, 1, 0, 1, 1, 0, 1, -1, 0, -1, -1, 0};
  const float uv[] = {0, 0, 1, 0, 1, 1, 0, 1};
  const std::uint16_t ind[] = {0, 3, 2, 0, 2, 1};
  static_assert(sizeof pos == kCardPositions && sizeof uv == kCardUvs && sizeof ind == kCardIndices);
  std::vector<unsigned char> bin(sizeof pos + sizeof uv + sizeof ind);
  std::memcpy(bin.data(), pos, sizeof pos);
  std::memcpy(bin.data() + sizeof pos, uv, sizeof uv);
  std::memcpy(bin.data() + sizeof pos + sizeof uv, ind, sizeof ind);
  return bin;
}

json textured_gltf(const std::string& image_uri, const json& sampler, const json& transform) {
  const std::vector<unsigned char> bin = card_bin();
  const std::size_t pos = kCardPositions, uv = kCardUvs, ind = kCardIndices;
  json info = {{"index", 0}};
  if (!transform.is_null()) info["extensions"] = {{"KHR_texture_transform", transform}};
  json doc = {
      {"asset", {{"version", "2.0"}}},
      {"scene", 0},
      {"scenes", json::array({{{"nodes", {0}}}})},
      {"nodes", json::array({{{"name", "card"}, {"mesh", 0}}})},
      {"meshes", json::array({{{"primitives", json::array({{{"attributes", {{"POSITION", 0}, {"TEXCOORD_0", 1}}},
                                                              {"indices", 2},
                                                              {"material", 0}}})}}})},
      {"materials", json::array({{{"pbrMetallicRoughness", {{"baseColorTexture", info}, {"metallicFactor", 0}}}}})},
      {"textures", json::array({{{"source", 0}, {"sampler", 0}}})},
      {"samplers", json::array({sampler})},
      {"images", json::array({{{"uri", image_uri}}})},
      {"accessors", json::array({{{"bufferView", 0}, {"componentType", 5126}, {"count", 4}, {"type", "VEC3"}},
                                 {{"bufferView", 1}, {"componentType", 5126}, {"count", 4}, {"type", "VEC2"}},
                                 {{"bufferView", 2}, {"componentType", 5123}, {"count", 6}, {"type", "SCALAR"}}})},
      {"bufferViews", json::array({{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", pos}},
                                   {{"buffer", 0}, {"byteOffset", pos}, {"byteLength", uv}},
                                   {{"buffer", 0}, {"byteOffset", pos + uv}, {"byteLength", ind}}})},
      {"buffers", json::array({{{"byteLength", bin.size()}}})},
  };
  doc["buffers"][0]["uri"] = test::data_uri(bin);
  return doc;
}

void write_checker_png(const std::string& path) {
  Image8 png{8, 8, {}};
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 8; ++x) {
      const bool red = (x + y) % 2 == 0;
      png.rgb.insert(png.rgb.end(), {static_cast<std::uint8_t>(red ? 255 : 0), 0, static_cast<std::uint8_t>(red ? 0 : 255)});
    }
  write_png(path, png);
}

TEST(TextureFiles, GltfTexturesSamplersAndTransformsAreRead) {
  test::TempDir dir;
  write_checker_png(dir.file("checker.png"));
  const json sampler = {{"wrapS", 33071}, {"wrapT", 33648}};  // clamp, mirrored repeat
  const json transform = {{"offset", {0.25, 0.5}}, {"scale", {2, 3}}, {"rotation", 0.5}};
  test::write_text(dir.file("card.gltf"), textured_gltf("checker.png", sampler, transform).dump());
  const SceneDesc s = load_scene_file(dir.file("card.gltf"));
  EXPECT_TRUE(s.warnings.empty());
  ASSERT_EQ(s.textures.size(), 1u);
  EXPECT_EQ(s.textures[0]->levels[0].width, 8);
  EXPECT_TRUE(s.textures[0]->srgb);
  const TextureRef& r = s.materials.at(0).base_color_texture;
  ASSERT_TRUE(r.present());
  EXPECT_EQ(r.wrap_s, Wrap::Clamp);
  EXPECT_EQ(r.wrap_t, Wrap::Mirror);
  EXPECT_EQ(r.offset, glm::vec2(0.25f, 0.5f));
  EXPECT_EQ(r.scale, glm::vec2(2.0f, 3.0f));
  EXPECT_FLOAT_EQ(r.rotation, 0.5f);
  ASSERT_EQ(s.objects.at(0).mesh.uv0.size(), 4u);
  EXPECT_EQ(s.objects[0].mesh.uv0[2], glm::vec2(1.0f, 1.0f));
}

TEST(TextureFiles, AClearCoatMirrorsByFresnelWhereItIsSmooth) {
  test::TempDir dir;
  write_checker_png(dir.file("checker.png"));
  for (const auto& [rough, weight] : {std::pair{0.0, 1.0f}, std::pair{0.05, 0.5f}, std::pair{0.5, 0.0f}}) {
    json doc = textured_gltf("checker.png", json::object(), nullptr);
    doc["materials"][0]["extensions"] = {
        {"KHR_materials_clearcoat", {{"clearcoatFactor", 1.0}, {"clearcoatRoughnessFactor", rough}}}};
    doc["extensionsUsed"] = {"KHR_materials_clearcoat"};
    test::write_text(dir.file("coat.gltf"), doc.dump());
    SceneDesc desc = load_scene_file(dir.file("coat.gltf"));
    EXPECT_NEAR(desc.materials.at(0).clearcoat, weight, 1e-6f) << rough;
    desc.camera = {.eye = {0, 0, 3}, .target = {0, 0, 0}, .up = {0, 1, 0}, .fov_deg = 45};
    Scene scene(desc);
    const SurfaceHit hit = card_hit(scene);
    const LocalShading s = shade_local(scene, hit, {0, 0, -1});
    // Head on, Fresnel of ior 1.5: 0.04 of the coat (a dielectric base mirrors nothing itself).
    EXPECT_NEAR(s.reflect_weight.x, 0.04f * weight, 1e-4f) << rough;
  }
}

TEST(TextureFiles, KhrMaterialsSpecularColoursAndWeighsTheDielectricF0) {
  test::TempDir dir;
  write_checker_png(dir.file("checker.png"));
  json doc = textured_gltf("checker.png", json::object(), nullptr);
  doc["materials"][0]["pbrMetallicRoughness"]["roughnessFactor"] = 0.5;
  doc["materials"][0]["extensions"] = {
      {"KHR_materials_specular", {{"specularFactor", 0.5}, {"specularColorFactor", {1.0, 0.5, 0.25}}}}};
  test::write_text(dir.file("spec.gltf"), doc.dump());
  const SceneDesc plain = load_scene_file(dir.file("spec.gltf"));
  const glm::vec3 f0 = 0.04f * glm::vec3(1.0f, 0.5f, 0.25f) * 0.5f;
  EXPECT_NEAR(glm::length(plain.materials.at(0).specular - f0 * 0.5f), 0.0f, 1e-6f);

  // With its textures: the checker's colour times the factor, per hit (red or blue).
  doc["materials"][0]["extensions"]["KHR_materials_specular"]["specularColorTexture"] = {{"index", 0}};
  test::write_text(dir.file("spec.gltf"), doc.dump());
  SceneDesc desc = load_scene_file(dir.file("spec.gltf"));
  ASSERT_TRUE(desc.materials.at(0).specular_texture.present());
  desc.camera = {.eye = {0, 0, 3}, .target = {0, 0, 0}, .up = {0, 1, 0}, .fov_deg = 45};
  Scene scene(desc);
  const Surface f = surface_of(scene, card_hit(scene));
  // The checker has no green; bilinear filtering mixes its red and blue, whose weights sum to 1.
  EXPECT_NEAR(f.specular.g, 0.0f, 1e-6f);
  EXPECT_NEAR(f.specular.r / (f0.r * 0.5f) + f.specular.b / (f0.b * 0.5f), 1.0f, 1e-3f);
}

TEST(TextureFiles, ObjSpecularShininessDissolveAndBumpMaps) {
  test::TempDir dir;
  write_checker_png(dir.file("checker.png"));
  test::write_text(dir.file("card.mtl"),
                   "newmtl card\nKd 1 1 1\nKs 0.5 0.5 0.5\nNs 100\nmap_Ks checker.png\nmap_Ns checker.png\n"
                   "map_d checker.png\nbump -bm 2 checker.png\n");
  test::write_text(dir.file("card.obj"),
                   "mtllib card.mtl\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\n"
                   "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl card\nf 1/1 2/2 3/3 4/4\n");
  const SceneDesc s = load_scene_file(dir.file("card.obj"));
  EXPECT_TRUE(s.warnings.empty()) << s.warnings.front();
  const Material& m = s.materials.at(0);
  EXPECT_TRUE(m.specular_texture.present());
  EXPECT_TRUE(m.shininess_texture.present());
  EXPECT_TRUE(m.alpha_texture.present());
  EXPECT_EQ(m.alpha_mode, AlphaMode::Blend);
  ASSERT_TRUE(m.normal_texture.present());
  // The checker as sRGB (Ks), as linear (Ns, d, the heights) and the heights' normal map.
  EXPECT_EQ(s.textures.size(), 3u);
  EXPECT_FALSE(s.textures.at(static_cast<std::size_t>(m.normal_texture.image))->srgb);
  EXPECT_NE(m.normal_texture.image, m.alpha_texture.image);
}

TEST(TextureFiles, AMissingOrBrokenImageIsAWarningNotAFailure) {
  test::TempDir dir;
  test::write_text(dir.file("broken.png"), "\x89PNG\r\n\x1a\n truncated");
  for (const char* uri : {"missing.png", "broken.png"}) {
    test::write_text(dir.file("card.gltf"), textured_gltf(uri, json::object(), nullptr).dump());
    const SceneDesc s = load_scene_file(dir.file("card.gltf"));
    EXPECT_FALSE(s.materials.at(0).base_color_texture.present()) << uri;
    ASSERT_EQ(s.warnings.size(), 1u) << uri;
    EXPECT_NE(s.warnings[0].find("material 0"), std::string::npos) << s.warnings[0];
    EXPECT_NE(s.warnings[0].find("factor alone"), std::string::npos) << s.warnings[0];
    EXPECT_EQ(s.warnings[0].find('\n'), std::string::npos);
  }
}

void expect_one_warning(const SceneDesc& s, const std::string& part, const std::string& what) {
  EXPECT_FALSE(s.materials.at(0).base_color_texture.present()) << what;
  ASSERT_EQ(s.warnings.size(), 1u) << what;
  EXPECT_NE(s.warnings[0].find(part), std::string::npos) << what << ": " << s.warnings[0];
  EXPECT_NE(s.warnings[0].find("factor alone"), std::string::npos) << s.warnings[0];
  EXPECT_EQ(s.warnings[0].find('\n'), std::string::npos);
}

// An image in a buffer view that reaches past its buffer (by 1 MiB, or 4 KB too long;
// in a GLB's BIN chunk or a data-URI buffer) is not read: tinygltf checks neither.
TEST(TextureFiles, AnImageViewOutsideItsBufferIsAWarningNotARead) {
  test::TempDir dir;
  std::vector<unsigned char> bin = card_bin();
  bin.resize(300);
  struct Case { const char* what; std::size_t offset, length; };
  for (const Case c : {Case{"1 MiB past", bin.size() + (1u << 20), 64}, Case{"4 KB too long", 200, 4096 + 100},
                       Case{"2 GiB long", 0, std::size_t{1} << 31}}) {
    json doc = textured_gltf("unused.png", json::object(), nullptr);
    doc["images"][0] = {{"bufferView", 3}, {"mimeType", "image/png"}};
    doc["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", c.offset}, {"byteLength", c.length}});
    doc["buffers"][0] = {{"byteLength", bin.size()}, {"uri", test::data_uri(bin)}};
    test::write_text(dir.file("uri.gltf"), doc.dump());
    expect_one_warning(load_scene_file(dir.file("uri.gltf")), "lies outside buffer 0", std::string(c.what) + ", data URI");

    doc["buffers"][0].erase("uri");
    const std::vector<unsigned char> glb = test::make_glb(doc.dump(), bin);
    test::write_text(dir.file("bin.glb"), std::string(glb.begin(), glb.end()));
    expect_one_warning(load_scene_file(dir.file("bin.glb")), "lies outside buffer 0", std::string(c.what) + ", GLB");
  }
}

// What a scene shows depends on its own folder alone: a file above it, at an absolute path,
// behind a link that leads out, or only in the folder a node was started in, is not read.
TEST(TextureFiles, FilesOutsideTheScenesFolderAreNotRead) {
  test::TempDir dir;
  namespace fs = std::filesystem;
  fs::create_directories(dir.file("scene/maps"));
  fs::create_directories(dir.file("started_here"));
  write_checker_png(dir.file("secret.png"));
  write_checker_png(dir.file("started_here/only_here.png"));
  write_checker_png(dir.file("scene/maps/checker.png"));
  fs::create_symlink(dir.file("secret.png"), dir.file("scene/maps/link.png"));
  const std::string scene = dir.file("scene/card.gltf");
  // Inside the folder, through a sub-folder and a `..` that stays in: read.
  test::write_text(scene, textured_gltf("maps/../maps/checker.png", json::object(), nullptr).dump());
  EXPECT_TRUE(load_scene_file(scene).materials.at(0).base_color_texture.present());
  for (const std::string& uri :
       std::vector<std::string>{"../secret.png", "maps/../../secret.png", dir.file("secret.png"), "maps/link.png"}) {
    test::write_text(scene, textured_gltf(uri, json::object(), nullptr).dump());
    // (an absolute URI is looked for inside the folder, as tinygltf joins them)
    expect_one_warning(load_scene_file(scene), uri[0] == '/' ? "no such file" : "outside the scene's folder", uri);
  }
  {
    const fs::path was = fs::current_path();
    fs::current_path(dir.file("started_here"));
    test::write_text(scene, textured_gltf("only_here.png", json::object(), nullptr).dump());
    const SceneDesc s = load_scene_file(scene);
    fs::current_path(was);
    expect_one_warning(s, "no such file", "the working folder's file");
  }
  // A buffer outside is an error that says why; an OBJ's library and maps likewise.
  json doc = textured_gltf("maps/checker.png", json::object(), nullptr);
  const std::vector<unsigned char> bin = card_bin();
  test::write_text(dir.file("card.bin"), std::string(bin.begin(), bin.end()));
  doc["buffers"][0]["uri"] = "../card.bin";
  test::write_text(scene, doc.dump());
  try {
    load_scene_file(scene);
    ADD_FAILURE() << "a buffer outside the folder was read";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("outside the scene's folder"), std::string::npos) << e.what();
  }
  test::write_text(dir.file("outside.mtl"), "newmtl card\nKd 1 0 0\n");
  test::write_text(dir.file("scene/card.mtl"), "newmtl card\nKd 1 1 1\nmap_Kd ../secret.png\n");
  for (const char* lib : {"../outside.mtl", "card.mtl"}) {
    test::write_text(dir.file("scene/card.obj"), std::string("mtllib ") + lib +
                                                     "\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\n"
                                                     "usemtl card\nf 1/1 2/2 3/3\n");
    const SceneDesc s = load_scene_file(dir.file("scene/card.obj"));
    ASSERT_EQ(s.warnings.size(), 1u) << lib;
    EXPECT_NE(s.warnings[0].find("outside the scene's folder"), std::string::npos) << s.warnings[0];
    EXPECT_TRUE(s.textures.empty()) << lib;
    if (std::string(lib) != "card.mtl") {
      EXPECT_EQ(s.materials.at(0).name, "default");
    }
  }
}

// A FIFO or a folder where a file is named is refused at once, never opened: a FIFO would
// hang the load, a folder was "out of memory".
TEST(TextureFiles, AFifoOrAFolderAsAFileIsRefusedNotWaitedOn) {
  test::TempDir dir;
  ASSERT_EQ(::mkfifo(dir.file("pipe").c_str(), 0600), 0);
  std::filesystem::create_directories(dir.file("folder"));
  for (const std::string uri : {"pipe", "folder", "folder/", "./"}) {
    test::write_text(dir.file("card.gltf"), textured_gltf(uri, json::object(), nullptr).dump());
    expect_one_warning(load_scene_file(dir.file("card.gltf")), "is not a regular file", uri);
  }
  json doc = textured_gltf("folder", json::object(), nullptr);
  doc["buffers"][0]["uri"] = "pipe";
  test::write_text(dir.file("card.gltf"), doc.dump());
  try {
    load_scene_file(dir.file("card.gltf"));
    ADD_FAILURE() << "a FIFO was read as a buffer";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("is not a regular file"), std::string::npos) << e.what();
  }
  test::write_text(dir.file("card.obj"), "mtllib pipe\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nf 1 2 3\n");
  const SceneDesc s = load_scene_file(dir.file("card.obj"));
  ASSERT_EQ(s.warnings.size(), 1u);
  EXPECT_NE(s.warnings[0].find("is not a regular file"), std::string::npos) << s.warnings[0];
}

TEST(TextureFiles, ObjMapKdWithWindowsSeparatorsAndVertexColours) {
  test::TempDir dir;
  write_checker_png(dir.file("checker.png"));
  test::write_text(dir.file("card.mtl"), "newmtl card\nKd 1 1 1\nmap_Kd .\\checker.png\nnewmtl lost\nmap_Kd none.png\n");
  test::write_text(dir.file("card.obj"),
                   "mtllib card.mtl\nv -1 -1 0 1 0 0\nv 1 -1 0 0 1 0\nv 1 1 0 0 0 1\nv -1 1 0 1 1 1\n"
                   "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl card\nf 1/1 2/2 3/3 4/4\n"
                   "o other\nusemtl lost\nf 1/1 2/2 3/3\n");
  const SceneDesc s = load_scene_file(dir.file("card.obj"));
  ASSERT_EQ(s.textures.size(), 1u);
  EXPECT_TRUE(s.materials.at(0).base_color_texture.present());
  ASSERT_EQ(s.warnings.size(), 1u);
  EXPECT_NE(s.warnings[0].find("material 'lost'"), std::string::npos) << s.warnings[0];
  const Mesh& m = s.objects.at(0).mesh;
  ASSERT_EQ(m.uv0.size(), m.positions.size());
  // OBJ's v = 0 is the image's bottom row: splitray's v = 1.
  EXPECT_EQ(m.uv0[0], glm::vec2(0.0f, 1.0f));
  ASSERT_EQ(m.colors.size(), m.positions.size());
  EXPECT_EQ(m.colors[0], glm::vec3(1, 0, 0));
}

}  // namespace
}  // namespace splitray
