// The scene as plain data: what loaders and builders produce and what the writer
// consumes. No Embree here; core/scene.h builds the acceleration structures from it.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "core/texture.h"

namespace splitray {

using ObjectId = std::uint32_t;
using MaterialId = std::uint32_t;

// The most lights a scene may have: shadow visibility is kept as one bit per light.
inline constexpr int kMaxLights = 16;

// Axis-aligned box; empty() until a point is added.
struct Bounds {
  glm::vec3 lo{std::numeric_limits<float>::infinity()};
  glm::vec3 hi{-std::numeric_limits<float>::infinity()};

  bool empty() const { return lo.x > hi.x || lo.y > hi.y || lo.z > hi.z; }
  void add(const glm::vec3& p) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  void add(const Bounds& b) {
    lo = glm::min(lo, b.lo);
    hi = glm::max(hi, b.hi);
  }
  glm::vec3 center() const { return 0.5f * (lo + hi); }
  glm::vec3 extent() const { return hi - lo; }
  // The box of this box's eight corners moved by m.
  Bounds transformed(const glm::mat4& m) const;
};

struct PbrFactors {
  glm::vec3 base{1.0f};
  float metallic = 0.0f, roughness = 1.0f, transmission = 0.0f;
  // KHR_materials_specular: a dielectric's F0 is min(specular_color, 1) * specular
  // (specular_color: F0 of the ior times specularColorFactor; 0.04 without the extension).
  glm::vec3 specular_color{0.04f};
  float specular = 1.0f;

  bool operator==(const PbrFactors&) const = default;
};

enum class AlphaMode : std::uint8_t { Opaque, Mask, Blend };

// Whitted material. Colours are linear RGB. See docs/shading.md for the model.
struct Material {
  std::string name;
  glm::vec3 diffuse{0.8f};      // Lambert colour
  glm::vec3 specular{0.0f};     // Blinn-Phong highlight colour
  float shininess = 32.0f;      // Blinn-Phong exponent
  glm::vec3 reflectance{0.0f};  // mirror reflection weight
  glm::vec3 transmission{0.0f}; // refraction weight (before Fresnel)
  float ior = 1.5f;             // index of refraction of the inside
  glm::vec3 emission{0.0f};     // emitted radiance, added unshadowed
  float clearcoat = 0.0f;       // a clear coat's mirror weight: adds Fresnel (ior 1.5) reflection
  // Textures (docs/scene_formats.md): the base colour (times the vertex colour) tints the
  // diffuse and transmission colours, and the specular and mirror ones by `metallic`; the
  // emissive one multiplies emission; occlusion (its red channel) the ambient term.
  float metallic = 0.0f;
  TextureRef base_color_texture, emissive_texture, occlusion_texture;
  // A tangent-space normal map (green up, as glTF), its x and y scaled by normal_scale;
  // tangents from the triangle's texture coordinates.
  TextureRef normal_texture;
  float normal_scale = 1.0f;
  // glTF's factors, where the colours above came from them: a metallic-roughness texture
  // (blue: metallic, green: roughness, times the factors) maps them anew at each hit.
  std::optional<PbrFactors> pbr;
  TextureRef metal_rough_texture;
  // KHR_materials_specular's specularColorTexture (RGB) and specularTexture (A), where pbr
  // is set; otherwise (OBJ map_Ks) specular_texture multiplies the specular and mirror
  // colours. shininess_texture (OBJ map_Ns): its red channel multiplies the exponent.
  TextureRef specular_texture, specular_weight_texture, shininess_texture;
  // Coverage: alpha times the base colour texture's alpha times alpha_texture's red (OBJ
  // map_d). Mask: where coverage is below the cutoff the surface is not there, for every
  // ray (an Embree filter of the object). Blend: the surface covers that share of the
  // pixel, and the rest of the light goes straight through (transmission without
  // refraction: a blended material does not bend light).
  AlphaMode alpha_mode = AlphaMode::Opaque;
  float alpha = 1.0f, alpha_cutoff = 0.5f;
  TextureRef alpha_texture;

  // Every texture the material reads, in one order (the scene hash, validation).
  std::array<const TextureRef*, 9> textures() const {
    return {&base_color_texture, &emissive_texture, &occlusion_texture, &normal_texture, &metal_rough_texture,
            &specular_texture, &specular_weight_texture, &shininess_texture, &alpha_texture};
  }

  bool operator==(const Material&) const = default;
};

struct Light {
  enum class Type { Point, Directional };
  std::string name;
  Type type = Type::Point;
  glm::vec3 position{0.0f};          // point lights
  glm::vec3 direction{0, -1, 0};     // directional lights: the way the light travels
  glm::vec3 intensity{1.0f};         // colour times strength; point lights fall off as 1/d^2
  bool shadows = true;               // casts shadow rays; without, it reaches every point it faces
  bool follows_eye = false;          // a headlight: a point light moved to the eye of every view rendered
  bool falls_off = true;             // a point light's 1/d^2; without, as a fixed-function GL light

  bool operator==(const Light&) const = default;
};

// A rectangle in the world that an off-axis camera looks through: a projection wall's
// screen. upper_right is lower_right + upper_left - lower_left.
struct Screen {
  glm::vec3 lower_left{-1, -1, 0};
  glm::vec3 lower_right{1, -1, 0};
  glm::vec3 upper_left{-1, 1, 0};

  bool operator==(const Screen&) const = default;
};

// Pinhole camera; fov_deg is the vertical field of view. With a screen, it is off-axis
// (a projection wall's view): rays go from the eye through the screen's rectangle, the
// image spans it exactly, and target, up and fov_deg are not used.
struct Camera {
  glm::vec3 eye{0, 0, 5};
  glm::vec3 target{0, 0, 0};
  glm::vec3 up{0, 1, 0};
  float fov_deg = 45.0f;
  std::optional<Screen> screen;

  bool operator==(const Camera&) const = default;
};

// Rays that leave the scene see `background` looking along -up, `zenith` along up, and a
// linear blend between (by the direction's up component): a studio's soft gradient that
// reflections and refractions see too.
struct Sky {
  glm::vec3 zenith{0.5f};
  glm::vec3 up{0, 1, 0};  // unit length

  bool operator==(const Sky&) const = default;
};

// Triangle mesh in the object's own space.
struct Mesh {
  std::vector<glm::vec3> positions;
  std::vector<glm::vec3> normals;          // per vertex, or empty (flat shading)
  std::vector<glm::vec2> uv0, uv1;         // texture coordinates per vertex, or empty
  std::vector<glm::vec3> colors;           // linear RGB per vertex (glTF COLOR_0), or empty
  std::vector<std::uint32_t> indices;      // three per triangle
  std::vector<MaterialId> materials;       // one per triangle

  std::size_t triangle_count() const { return indices.size() / 3; }
  bool operator==(const Mesh&) const = default;
};

// One manipulable thing: a mesh with a transform. Its id is its index in SceneDesc::objects.
struct ObjectDesc {
  std::string name;         // unique in the scene
  Mesh mesh;
  glm::mat4 transform{1.0f};  // object to world
  bool ground = false;        // the ground apply_look() laid under a model (not the file's)

  Bounds local_bounds() const;
  Bounds world_bounds() const { return local_bounds().transformed(transform); }
};

// A name that selects several objects at once: a glTF node with children selects its
// whole subtree, so a door moves with its handle.
struct Group {
  std::string name;
  std::vector<ObjectId> objects;
};

struct SceneDesc {
  std::vector<ObjectDesc> objects;
  std::vector<Material> materials;
  std::vector<Light> lights;
  std::vector<Group> groups;
  std::vector<std::shared_ptr<const TextureImage>> textures;  // decoded once, shared by copies
  std::vector<std::string> warnings;  // what the loader could not use (a missing image), one line each
  Camera camera;
  glm::vec3 ambient{0.05f};     // ambient light, times the diffuse colour
  glm::vec3 background{0.0f};   // radiance of rays that leave the scene (looking down, with a sky)
  std::optional<Sky> sky;       // a vertical gradient instead of the one background colour
  // What the file itself gave; the rest is filled in by apply_look() (scene_look.h).
  bool camera_given = true;
  bool background_given = true;
  bool up_given = true;           // the format defines the up axis (glTF: +Y); OBJ does not
  std::string lighting = "file";  // where the lights came from: "file", "rig", "headlight"
  std::string up_assumed;         // where !up_given: the axis apply_look() took, "y" or "z"

  // Throws splitray::Error naming what is inconsistent (index out of range, NaN, ...).
  void validate() const;
  Bounds bounds() const;
  // The same without the ground apply_look() added: what framing and motion scale by.
  Bounds model_bounds() const;
  // The objects a name selects: an object's own name, or a group's. Throws if unknown.
  std::vector<ObjectId> resolve(const std::string& name) const;
  // Adds a material and returns its id.
  MaterialId add_material(Material m);
};

}  // namespace splitray
