// The glTF metallic-roughness model mapped onto the Whitted rule (docs/scene_formats.md,
// "Materials"): one definition, used by the loader for a material's factors and by the
// shading where a metallic-roughness texture changes them per hit.
#pragma once

#include <algorithm>

#include <glm/glm.hpp>

namespace splitray {

template <class T>
struct WhittedColours {
  glm::vec<3, T> diffuse, specular, reflectance, transmission;
  T shininess;
};

// base colour, metallic m, roughness r and transmission t, each clamped to [0, 1] by the
// caller, and a dielectric's F0 (0.04; KHR_materials_specular changes it):
// F0 = mix(f0_dielectric, base, m); only smooth metals mirror.
template <class T>
WhittedColours<T> whitted_from_pbr(const glm::vec<3, T>& base, T m, T r, T t,
                                   const glm::vec<3, T>& f0_dielectric = glm::vec<3, T>(T(0.04))) {
  const glm::vec<3, T> f0 = glm::mix(f0_dielectric, base, m);
  const T r4 = r * r * r * r;
  return {base * (T(1) - m) * (T(1) - t), f0 * (T(1) - r),
          r < T(0.1) ? f0 * (T(1) - r / T(0.1)) * m : glm::vec<3, T>(T(0)), t * base,
          std::clamp(T(2) / std::max(r4, T(1e-4)) - T(2), T(1), T(10000))};
}

// KHR_materials_specular: a dielectric's F0 from the specular colour (F0 of the ior times
// specularColorFactor, and its texture) and the specular weight (specularFactor, and its
// texture's alpha).
template <class T>
glm::vec<3, T> dielectric_f0(const glm::vec<3, T>& specular_color, T specular) {
  return glm::min(specular_color, glm::vec<3, T>(T(1))) * specular;
}

// A dielectric's F0 at normal incidence from its index of refraction.
template <class T>
T f0_of_ior(T ior) {
  const T r = (ior - T(1)) / (ior + T(1));
  return r * r;
}

}  // namespace splitray
