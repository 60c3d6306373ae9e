#include "core/scene_look.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/names.h"
#include "core/scene_builders.h"

namespace splitray {

namespace {

// The brightest a lit diffuse surface may get before exposure: below the PNG's white.
constexpr float kWhite = 0.95f;

glm::vec3 up_vector(UpAxis up) { return up == UpAxis::Y ? glm::vec3(0, 1, 0) : glm::vec3(0, 0, 1); }
// The direction the model's front faces: glTF's +Z; with Z up, -Y (as Blender's front view).
glm::vec3 front_vector(UpAxis up) { return up == UpAxis::Y ? glm::vec3(0, 0, 1) : glm::vec3(0, -1, 0); }

struct Sphere {
  glm::vec3 center{0.0f};
  float radius = 1.0f;
};

Sphere bounding_sphere(const Bounds& b) {
  if (b.empty()) return {};
  Sphere s{b.center(), 0.5f * glm::length(b.extent())};
  if (!(s.radius > 0.0f) || !std::isfinite(s.radius)) s.radius = 1.0f;
  return s;
}

// A direction at azimuth `az` (from `toward` about `up`, positive towards `right`) and
// elevation `el` (above the plane), in degrees.
glm::vec3 direction(const glm::vec3& toward, const glm::vec3& right, const glm::vec3& up, float az, float el) {
  const float a = glm::radians(az), e = glm::radians(el);
  return glm::normalize(std::cos(e) * (std::cos(a) * toward + std::sin(a) * right) + std::sin(e) * up);
}

float max_diffuse(const SceneDesc& scene) {
  float m = 0.0f;
  for (const Material& mat : scene.materials) m = std::max({m, mat.diffuse.x, mat.diffuse.y, mat.diffuse.z});
  return m > 0.05f ? m : 1.0f;
}

float max_channel(const glm::vec3& v) { return std::max({v.x, v.y, v.z}); }

// The largest sum of the lights' n.l terms over every normal direction (sampled finely):
// what the brightest diffuse point of the model can receive.
float peak_irradiance(const std::vector<Light>& lights) {
  constexpr int kNormals = 4096;
  float peak = 0.0f;
  for (int i = 0; i < kNormals; ++i) {
    // A Fibonacci sphere: evenly spread normals.
    const float z = 1.0f - 2.0f * (static_cast<float>(i) + 0.5f) / kNormals;
    const float r = std::sqrt(std::max(0.0f, 1.0f - z * z));
    const float phi = 2.39996323f * static_cast<float>(i);
    const glm::vec3 n{r * std::cos(phi), r * std::sin(phi), z};
    float sum = 0.0f;
    for (const Light& l : lights) sum += max_channel(l.intensity) * std::max(0.0f, -glm::dot(n, l.direction));
    peak = std::max(peak, sum);
  }
  return peak;
}

// Key, fill and rim around the scene's camera: the key from above on the camera's left
// with shadows, a weaker fill low on its right and a rim from behind, both without.
std::vector<Light> rig(const SceneDesc& scene) {
  const Camera& c = scene.camera;
  const glm::vec3 f = glm::normalize(c.target - c.eye);
  const glm::vec3 r = glm::normalize(glm::cross(f, c.up));
  const glm::vec3 u = glm::cross(r, f);
  struct Part {
    const char* name;
    float az, el, strength;
    glm::vec3 colour;
    bool shadows;
  };
  const Part parts[] = {{"rig_key", -45.0f, 45.0f, 1.0f, {1.0f, 0.97f, 0.92f}, true},
                        {"rig_fill", 60.0f, 15.0f, 0.4f, {0.92f, 0.96f, 1.0f}, false},
                        {"rig_rim", 180.0f, 50.0f, 0.6f, {1.0f, 1.0f, 1.0f}, false}};
  std::vector<Light> lights;
  for (const Part& p : parts) {
    Light l;
    l.name = p.name;
    l.type = Light::Type::Directional;
    l.direction = -direction(-f, r, u, p.az, p.el);
    l.intensity = p.strength * p.colour;
    l.shadows = p.shadows;
    lights.push_back(l);
  }
  // Exposure: the brightest diffuse surface (the largest diffuse colour, facing the peak
  // of the rig, with the ambient term) just below white.
  const float rho = max_diffuse(scene);
  const float budget = std::max(0.1f, kWhite / rho - max_channel(scene.ambient));
  const float scale = budget / peak_irradiance(lights);
  for (Light& l : lights) l.intensity *= scale;
  return lights;
}

Light headlight(const SceneDesc& scene) {
  Light l;
  l.name = "headlight";
  l.type = Light::Type::Point;
  l.position = scene.camera.eye;
  l.follows_eye = true;
  // Without fall-off, so that the exposure holds wherever the eye goes: the brightest
  // diffuse surface, facing the eye, just below white.
  l.falls_off = false;
  l.intensity = glm::vec3(std::max(0.1f, kWhite / max_diffuse(scene) - max_channel(scene.ambient)));
  return l;
}

// The ground: a square of matte grey, kGroundSpan times the model's size a side, centred
// under it a thousandth of its size below its lowest point (so that a flat base does not
// fight the ground for the same depth), facing up. It is laid after the rig, whose
// exposure the model's materials decide alone.
constexpr float kGroundSpan = 12.0f;
constexpr float kGroundGap = 1e-3f;
const glm::vec3 kGroundColour{0.45f};

void add_ground(SceneDesc& scene, UpAxis up_axis) {
  const Bounds b = scene.model_bounds();
  if (b.empty()) return;
  const float size = std::max(glm::length(b.extent()), 1e-6f);
  const glm::vec3 up = up_vector(up_axis);
  const int axis = up_axis == UpAxis::Z ? 2 : 1;
  glm::vec3 centre = 0.5f * (b.lo + b.hi);
  centre[axis] = b.lo[axis] - kGroundGap * size;
  // Two sides across the up axis, in the order whose cross product is up.
  const glm::vec3 right{1.0f, 0.0f, 0.0f}, away = glm::cross(up, right);
  Material m;
  m.name = "ground";
  m.diffuse = kGroundColour;
  const MaterialId mat = scene.add_material(m);
  NameSet names;
  for (const ObjectDesc& o : scene.objects) names.take(o.name);
  ObjectDesc ground;
  ground.name = names.take("ground");
  ground.mesh = quad_mesh(centre, 0.5f * kGroundSpan * size * right, 0.5f * kGroundSpan * size * away, mat);
  ground.ground = true;
  scene.objects.push_back(std::move(ground));
}

}  // namespace

LightsMode parse_lights_mode(const std::string& w) {
  if (w == "auto") return LightsMode::Auto;
  if (w == "file") return LightsMode::File;
  if (w == "rig") return LightsMode::Rig;
  if (w == "headlight") return LightsMode::Headlight;
  static const std::string modes[] = {"auto", "file", "rig", "headlight"};
  throw Error("--lights expects auto, file, rig or headlight, got '" + w + "'" + did_you_mean(w, modes));
}

GroundMode parse_ground_mode(const std::string& w) {
  if (w == "auto") return GroundMode::Auto;
  if (w == "on") return GroundMode::On;
  if (w == "off") return GroundMode::Off;
  static const std::string modes[] = {"auto", "on", "off"};
  throw Error("--ground expects auto, on or off, got '" + w + "'" + did_you_mean(w, modes));
}

const char* ground_mode_name(GroundMode mode) {
  switch (mode) {
    case GroundMode::Auto: return "auto";
    case GroundMode::On: return "on";
    case GroundMode::Off: return "off";
  }
  return "?";
}

UpAxis parse_up_axis(const std::string& w) {
  if (w == "y" || w == "Y") return UpAxis::Y;
  if (w == "z" || w == "Z") return UpAxis::Z;
  throw Error("--up expects y or z, got '" + w + "'");
}

ViewPreset parse_view_preset(const std::string& w) {
  if (w == "front") return ViewPreset::Front;
  if (w == "back") return ViewPreset::Back;
  if (w == "left") return ViewPreset::Left;
  if (w == "right") return ViewPreset::Right;
  if (w == "top") return ViewPreset::Top;
  if (w == "iso") return ViewPreset::Iso;
  static const std::string views[] = {"front", "back", "left", "right", "top", "iso"};
  throw Error("--camera expects a view (front, back, left, right, top or iso) or KEY=VALUE (eye, target, up, fov), "
              "got '" + w + "'" + did_you_mean(w, views));
}

const char* look_usage() {
  return R"(  --lights MODE          auto (default): the file's lights, or the rig when it has none;
                         file: the file's only; rig: key, fill and rim placed from the
                         scene's camera; headlight: one light at the eye, following it
  --up y|z               the scene's up axis where the file has no camera (default: y, as
                         glTF defines; OBJ files are often z-up)
)";
}

std::string up_axis_note(const SceneDesc& scene) {
  if (scene.up_assumed.empty()) return {};
  return "up " + scene.up_assumed + " (the file does not say; --up " + (scene.up_assumed == "z" ? "y" : "z") +
         " turns it)";
}

const char* lights_mode_name(LightsMode mode) {
  switch (mode) {
    case LightsMode::Auto: return "auto";
    case LightsMode::File: return "file";
    case LightsMode::Rig: return "rig";
    case LightsMode::Headlight: return "headlight";
  }
  return "?";
}

Camera frame_view(const Bounds& bounds, UpAxis up_axis, ViewPreset view, float aspect, float fov_deg) {
  const Sphere s = bounding_sphere(bounds);
  // Looking at the front, +X is on the right for both axes.
  const glm::vec3 up = up_vector(up_axis), front = front_vector(up_axis), right = glm::cross(up, front);
  glm::vec3 from;  // from the centre towards the eye
  glm::vec3 cam_up = up;
  switch (view) {
    case ViewPreset::Front: from = front; break;
    case ViewPreset::Back: from = -front; break;
    case ViewPreset::Left: from = -right; break;
    case ViewPreset::Right: from = right; break;
    case ViewPreset::Top:
      from = up;
      cam_up = -front;  // the front at the bottom of the image
      break;
    case ViewPreset::Iso: from = direction(front, right, up, kIsoAzimuthDeg, kIsoElevationDeg); break;
  }
  // The bounding box fits the image, with a small margin: each corner inside both fields
  // of view, and the box's image centred (a box seen from an angle projects off-centre).
  const glm::vec3 forward = -from, cam_right = glm::normalize(glm::cross(forward, cam_up)),
                  true_up = glm::cross(cam_right, forward);
  const float tan_v = std::tan(0.5f * glm::radians(fov_deg)) / kFramingMargin;
  const float tan_h = tan_v * std::max(aspect, 1e-3f);
  const glm::vec3 lo = bounds.empty() ? glm::vec3(-1.0f) : bounds.lo, hi = bounds.empty() ? glm::vec3(1.0f) : bounds.hi;
  glm::vec3 centre = 0.5f * (lo + hi);
  float distance = 0.0f;
  for (int pass = 0; pass < 3; ++pass) {
    // The distance at which every corner is inside, looking at `centre`.
    distance = 1e-6f + glm::length(hi - lo) * 1e-3f;
    for (int k = 0; k < 8; ++k) {
      const glm::vec3 p = glm::vec3(k & 1 ? hi.x : lo.x, k & 2 ? hi.y : lo.y, k & 4 ? hi.z : lo.z) - centre;
      const float depth = glm::dot(p, forward);
      distance = std::max({distance, std::abs(glm::dot(p, cam_right)) / tan_h - depth,
                           std::abs(glm::dot(p, true_up)) / tan_v - depth});
    }
    if (pass == 2) break;
    // Move the centre (eye and target together) to the middle of the corners' image.
    glm::vec2 smin(1e30f), smax(-1e30f);
    for (int k = 0; k < 8; ++k) {
      const glm::vec3 p = glm::vec3(k & 1 ? hi.x : lo.x, k & 2 ? hi.y : lo.y, k & 4 ? hi.z : lo.z) - centre;
      const float depth = std::max(distance + glm::dot(p, forward), 1e-6f);
      const glm::vec2 q(glm::dot(p, cam_right) / depth, glm::dot(p, true_up) / depth);
      smin = glm::min(smin, q);
      smax = glm::max(smax, q);
    }
    const glm::vec2 mid = 0.5f * (smin + smax);
    centre += distance * (mid.x * cam_right + mid.y * true_up);
  }
  Camera c;
  c.target = centre;
  c.eye = centre + distance * from;
  c.up = cam_up;
  c.fov_deg = fov_deg;
  return c;
}

void apply_look(SceneDesc& scene, const Look& look) {
  if (!scene.up_given) scene.up_assumed = look.up == UpAxis::Z ? "z" : "y";
  if (!scene.camera_given) scene.camera = frame_view(scene.model_bounds(), look.up, ViewPreset::Iso, 16.0f / 9.0f);
  if (!scene.background_given) {
    // Mid grey below to light grey above (linear): neutral behind any model, and a
    // gradient that mirrors and glass show the way up in.
    scene.background = {0.12f, 0.12f, 0.13f};
    scene.sky = Sky{{0.5f, 0.52f, 0.56f}, up_vector(look.up)};
  }
  LightsMode mode = look.lights;
  if (mode == LightsMode::Auto) mode = scene.lights.empty() ? LightsMode::Rig : LightsMode::File;
  switch (mode) {
    case LightsMode::File: scene.lighting = scene.lights.empty() ? "none" : "file"; break;
    case LightsMode::Rig:
      scene.lights = rig(scene);
      scene.lighting = "rig";
      break;
    case LightsMode::Headlight:
      scene.lights = {headlight(scene)};
      scene.lighting = "headlight";
      break;
    case LightsMode::Auto: break;
  }
  if (look.ground == GroundMode::On || (look.ground == GroundMode::Auto && !scene.background_given))
    add_ground(scene, look.up);
}

}  // namespace splitray
