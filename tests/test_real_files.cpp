// Real files that no one here wrote: Debian's assimp-testmodels (deploy/install_deps.sh
// installs them; without them these tests skip).
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "core/image.h"
#include "core/scene.h"
#include "core/scene_builders.h"
#include "core/scene_look.h"
#include "core/tracer.h"

namespace splitray {
namespace {

const std::string kModels = "/usr/share/assimp/models/";

bool have(const std::string& file) { return std::filesystem::exists(kModels + file); }

// On linear values clamped to [0, 1] (core/warp.h's psnr compares sRGB bytes).
double linear_psnr(const Image& a, const Image& b) {
  double se = 0.0;
  for (std::size_t i = 0; i < a.pixels().size(); ++i) {
    const glm::vec3 d = glm::clamp(a.pixels()[i], 0.0f, 1.0f) - glm::clamp(b.pixels()[i], 0.0f, 1.0f);
    se += glm::dot(d, d);
  }
  const double mse = se / (3.0 * static_cast<double>(a.pixels().size()));
  return mse > 0.0 ? 10.0 * std::log10(1.0 / mse) : 1e9;
}

TEST(RealFiles, DracoCompressedEngineMatchesItsUncompressedOriginal) {
  const std::string draco = "glTF2/draco/2CylinderEngine.gltf", plain = "glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb";
  if (!have(draco) || !have(plain)) GTEST_SKIP() << "assimp-testmodels is not installed";
  const SceneDesc a = load_scene(kModels + draco), b = load_scene(kModels + plain);
  ASSERT_EQ(a.objects.size(), b.objects.size());
  // Draco's encoder drops degenerate triangles (this file: 9 %): about as many, not the same.
  std::size_t ta = 0, tb = 0;
  for (std::size_t i = 0; i < a.objects.size(); ++i) {
    ta += a.objects[i].mesh.triangle_count();
    tb += b.objects[i].mesh.triangle_count();
  }
  EXPECT_GT(ta, 100000u);
  EXPECT_NEAR(static_cast<double>(ta), static_cast<double>(tb), 0.15 * static_cast<double>(tb));
  // Draco quantises positions (this file: 14 bits over each mesh's extent): the bounds agree
  // to 1e-3 of the scene's size, and the image to within its shading noise.
  const Bounds ba = a.bounds(), bb = b.bounds();
  const float size = glm::length(bb.extent());
  EXPECT_LT(glm::length(ba.lo - bb.lo), 1e-3f * size);
  EXPECT_LT(glm::length(ba.hi - bb.hi), 1e-3f * size);
  Scene sa(a), sb(b);
  const Camera camera = frame_view(bb, UpAxis::Y, ViewPreset::Iso, 16.0f / 9.0f);
  const Image ia = Tracer(sa, 1).render(camera, 96, 54), ib = Tracer(sb, 1).render(camera, 96, 54);
  EXPECT_GT(linear_psnr(ia, ib), 35.0);
}

TEST(RealFiles, TexturedFilesAreNotWhite) {
  struct Case {
    const char* file;
    std::size_t textures;
  };
  for (const Case c : {Case{"glTF2/BoxTextured-glTF-Binary/BoxTextured.glb", 1},
                       Case{"glTF2/BoxTextured-glTF/BoxTextured.gltf", 1}, Case{"OBJ/spider.obj", 5},
                       Case{"glTF2/textureTransform/TextureTransformTest.gltf", 5}}) {
    if (!have(c.file)) GTEST_SKIP() << "assimp-testmodels is not installed";
    const SceneDesc s = load_scene(kModels + c.file);
    EXPECT_EQ(s.textures.size(), c.textures) << c.file;
    EXPECT_TRUE(s.warnings.empty()) << c.file << ": " << (s.warnings.empty() ? "" : s.warnings[0]);
    // The image has colour: some pixel's channels differ (a grey or white model has none).
    Scene scene(s);
    const Image img = Tracer(scene, 1).render(scene.camera(), 64, 36);
    float chroma = 0.0f;
    for (const glm::vec3& p : img.pixels())
      chroma = std::max(chroma, std::max({p.r, p.g, p.b}) - std::min({p.r, p.g, p.b}));
    EXPECT_GT(chroma, 0.15f) << c.file;
  }
}

}  // namespace
}  // namespace splitray
