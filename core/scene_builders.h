// Scenes built in code: the demo, and the small analytic scenes of the tests. One set of
// builders serves the demo, the tests and the benchmarks.
#pragma once

#include <string>
#include <vector>

#include "core/scene_desc.h"
#include "core/scene_look.h"

namespace splitray {

// Mesh primitives, in their own space, all triangles of one material.
Mesh box_mesh(const glm::vec3& lo, const glm::vec3& hi, MaterialId material);
Mesh sphere_mesh(const glm::vec3& center, float radius, int segments, MaterialId material);
// A rectangle in the plane through `center` spanned by u and v (half-extents), facing u x v.
Mesh quad_mesh(const glm::vec3& center, const glm::vec3& u, const glm::vec3& v, MaterialId material);
// Appends b's triangles to a.
void append_mesh(Mesh& a, const Mesh& b);

// Adds an object and returns its id.
ObjectId add_object(SceneDesc& scene, std::string name, Mesh mesh, const glm::mat4& transform = glm::mat4(1.0f));

// The demo after the paper's figures: a car-like body with a separate door (with its
// handle, grouped as "door") and a window, a mirror, a glass sphere, a floor, two lights.
SceneDesc demo_scene();

// The demo scene with its sphere tessellated to about `triangles` triangles in all, for
// benchmarks that need a heavy R.
SceneDesc demo_scene_heavy(int triangles);

// A small scene for the exactness tests, with an object of O for each hard case: a
// mirror wall and a glass slab of R, an R occluder ("shade") casting a shadow on the
// floor, a point and a directional light; O candidates "probe" (a box) and "ball" (a
// sphere) start in front of the mirror.
SceneDesc stress_scene();

// Where warping is hard: a mirror floor and a mirror wall that fill much of the view,
// a glass sphere, matte and glossy boxes to be seen in them ("probe", a box, is the O
// candidate), a matte back wall, a point and a directional light.
SceneDesc mirrors_scene();

// Gives the named objects (and groups) a procedural checker texture of `texels` a side as
// their base colour and emission, a normal map of waves, planar texture coordinates from
// their positions and vertex colours: the textured variant of a scene, for the tests and
// benchmarks.
void add_checker_textures(SceneDesc& scene, const std::vector<std::string>& names, int texels = 64);
// Gives the named objects' materials a checker of `cells` a side in their base colour's
// alpha, on their texture coordinates (add_checker_textures gives them some): Mask cuts
// the odd cells out, Blend makes them cover a quarter of the light.
void add_checker_cutouts(SceneDesc& scene, const std::vector<std::string>& names, int cells = 8,
                         AlphaMode mode = AlphaMode::Mask);

// The built-in scene of a name ("demo"), or nullptr-equivalent: throws if unknown.
// Built-in names: "demo", "stress", "mirrors".
bool is_builtin_scene(const std::string& name);
SceneDesc builtin_scene(const std::string& name);

// A scene named on a command line: a built-in name ("demo") or a scene file's path, with
// what the file leaves out decided by `look` (scene_look.h).
SceneDesc load_scene(const std::string& name_or_path, const Look& look = {});

}  // namespace splitray
