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
// caller: F0 = mix(0.04, base, m); only smooth metals mirror.
template <class T>
WhittedColours<T> whitted_from_pbr(const glm::vec<3, T>& base, T m, T r, T t) {
  const glm::vec<3, T> f0 = glm::mix(glm::vec<3, T>(T(0.04)), base, m);
  const T r4 = r * r * r * r;
  return {base * (T(1) - m) * (T(1) - t), f0 * (T(1) - r),
          r < T(0.1) ? f0 * (T(1) - r / T(0.1)) * m : glm::vec<3, T>(T(0)), t * base,
          std::clamp(T(2) / std::max(r4, T(1e-4)) - T(2), T(1), T(10000))};
}

}  // namespace splitray
