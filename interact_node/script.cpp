#include "interact_node/script.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/camera.h"
#include "core/error.h"

namespace splitray {

namespace {

using nlohmann::json;

struct Context {
  std::string where;  // "FILE: frame N"
  [[noreturn]] void fail(const std::string& what) const { throw Error(where + ": " + what); }
};

glm::vec3 vec3_of(const Context& c, const json& j, const char* key) {
  if (!j.is_array() || j.size() != 3) c.fail(std::string("'") + key + "' must be an array of 3 numbers");
  glm::vec3 v;
  for (int i = 0; i < 3; ++i) {
    if (!j[i].is_number()) c.fail(std::string("'") + key + "' must be an array of 3 numbers");
    v[i] = j[i].get<float>();
    if (!std::isfinite(v[i])) c.fail(std::string("'") + key + "' is not finite");
  }
  return v;
}

const json& field(const Context& c, const json& obj, const char* key) {
  auto it = obj.find(key);
  if (it == obj.end()) c.fail(std::string("missing '") + key + "'");
  return *it;
}

std::vector<ObjectId> objects_of(const Context& c, const json& j, const SceneDesc& scene) {
  if (!j.is_string()) c.fail("'object' must be a name");
  try {
    return scene.resolve(j.get<std::string>());
  } catch (const Error& e) {
    c.fail(e.what());
  }
}

void only_keys(const Context& c, const json& obj, std::initializer_list<const char*> keys, const char* what) {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    bool known = false;
    for (const char* k : keys) known |= it.key() == k;
    if (!known) c.fail(std::string("unknown key '") + it.key() + "' in " + what);
  }
}

// One frame, against the camera and head the frames before it left (both persist, each
// key of theirs separately).
ScriptFrame frame_of(const json& f, const Context& c, const SceneDesc& scene, Camera& camera, HeadPose& head,
                     double& t_ms) {
  if (!f.is_object()) c.fail("a frame must be an object");
  only_keys(c, f, {"t_ms", "camera", "select", "hover", "translate", "rotate", "head"}, "the frame");
  ScriptFrame out;
  if (f.contains("t_ms")) {
    const json& j = f["t_ms"];
    if (!j.is_number()) c.fail("'t_ms' must be a number (ms from the script's start)");
    const double t = j.get<double>();
    if (!std::isfinite(t) || t < 0.0) c.fail("'t_ms' must be a finite time of at least 0");
    if (t < t_ms) c.fail("'t_ms' goes back in time: " + std::to_string(t) + " after " + std::to_string(t_ms));
    t_ms = t;
    out.t_ms = t;
  }
  if (f.contains("camera")) {
    const json& j = f["camera"];
    if (!j.is_object()) c.fail("'camera' must be an object");
    only_keys(c, j, {"eye", "target", "up", "fov_deg"}, "'camera'");
    if (j.contains("eye")) camera.eye = vec3_of(c, j["eye"], "eye");
    if (j.contains("target")) camera.target = vec3_of(c, j["target"], "target");
    if (j.contains("up")) camera.up = vec3_of(c, j["up"], "up");
    if (j.contains("fov_deg")) {
      if (!j["fov_deg"].is_number()) c.fail("'fov_deg' must be a number");
      camera.fov_deg = j["fov_deg"].get<float>();
    }
    if (const std::string problem = camera_problem(camera); !problem.empty()) c.fail("the camera " + problem);
    out.camera = camera;
  }
  if (f.contains("head")) {
    const json& j = f["head"];
    if (!j.is_object()) c.fail("'head' must be an object");
    only_keys(c, j, {"position", "right"}, "'head'");
    if (j.contains("position")) head.position = vec3_of(c, j["position"], "position");
    if (j.contains("right")) {
      const glm::vec3 right = vec3_of(c, j["right"], "right");
      if (!(glm::length(right) > 0.0f)) c.fail("'right' must not be zero");
      head.right = glm::normalize(right);
    }
    out.head = head;
  }
  for (const char* key : {"select", "hover"}) {
    if (!f.contains(key)) continue;
    const json& j = f[key];
    if (!j.is_array()) c.fail(std::string("'") + key + "' must be an array of names");
    std::vector<ObjectId> ids;
    for (const json& name : j) {
      const auto more = objects_of(c, name, scene);
      ids.insert(ids.end(), more.begin(), more.end());
    }
    (std::string(key) == "select" ? out.select : out.hover) = ids;
  }
  if (f.contains("translate")) {
    const json& j = f["translate"];
    if (!j.is_object()) c.fail("'translate' must be an object");
    only_keys(c, j, {"object", "by"}, "'translate'");
    out.translate = ScriptFrame::Translate{objects_of(c, field(c, j, "object"), scene), vec3_of(c, field(c, j, "by"), "by")};
  }
  if (f.contains("rotate")) {
    const json& j = f["rotate"];
    if (!j.is_object()) c.fail("'rotate' must be an object");
    only_keys(c, j, {"object", "axis", "deg", "pivot"}, "'rotate'");
    ScriptFrame::Rotate r{objects_of(c, field(c, j, "object"), scene), vec3_of(c, field(c, j, "axis"), "axis"), 0.0f, {}};
    if (glm::length(r.axis) == 0.0f) c.fail("'axis' must not be zero");
    const json& deg = field(c, j, "deg");
    if (!deg.is_number()) c.fail("'deg' must be a number");
    r.deg = deg.get<float>();
    if (j.contains("pivot")) r.pivot = vec3_of(c, j["pivot"], "pivot");
    out.rotate = r;
  }
  return out;
}

// Thrown from the parser's callback when the caller asks to stop early.
struct StopParsing {};

// Names whose objects (SceneDesc::resolve) are exactly `ids`, each object once: an
// object's own name where that resolves to it alone, else the group of that name when
// it lies inside `ids` (an object that is also a node with children names its subtree).
std::vector<std::string> names_of(const std::vector<ObjectId>& ids, const SceneDesc& scene) {
  std::vector<std::string> names;
  std::vector<ObjectId> covered;
  auto in = [](const std::vector<ObjectId>& v, ObjectId id) {
    return std::find(v.begin(), v.end(), id) != v.end();
  };
  for (ObjectId id : ids) {
    if (in(covered, id)) continue;
    const std::string& name = scene.objects[id].name;
    const std::vector<ObjectId> set = scene.resolve(name);
    for (ObjectId m : set)
      if (!in(ids, m) || in(covered, m))
        throw Error("--state-out: '" + name + "' names a group, so it cannot be named alone in a script");
    names.push_back(name);
    covered.insert(covered.end(), set.begin(), set.end());
  }
  return names;
}

}  // namespace

std::size_t for_each_script_frame(const std::string& text, const std::string& where, const SceneDesc& scene,
                                  const Camera& start,
                                  const std::function<bool(std::size_t, const ScriptFrame&)>& on_frame) {
  Camera camera = start;
  HeadPose head;
  double t_ms = 0.0;
  std::size_t count = 0;
  // Where the parser is: each element of the root's "frames" array is converted as soon as
  // it is whole and then dropped from the document, so that memory stays flat however
  // many frames there are.
  std::string root_key;
  bool in_frames = false, had_frames = false;
  auto callback = [&](int depth, json::parse_event_t event, json& parsed) {
    using E = json::parse_event_t;
    if (depth == 1 && event == E::key) {
      root_key = parsed.get<std::string>();
      if (root_key == "frames" && had_frames) Context{where}.fail("'frames' is given twice");
    }
    if (depth == 1 && event == E::array_start && root_key == "frames") in_frames = had_frames = true;
    if (depth == 1 && event == E::array_end) in_frames = false;
    if (!in_frames || depth != 2 || !(event == E::object_end || event == E::array_end || event == E::value))
      return true;
    const std::size_t i = count++;
    const ScriptFrame frame =
        frame_of(parsed, Context{where + ": frame " + std::to_string(i)}, scene, camera, head, t_ms);
    if (!on_frame(i, frame)) throw StopParsing{};
    return false;  // dropped: the frame is done with
  };
  json root;
  try {
    root = json::parse(text, callback);
  } catch (const json::exception& e) {
    throw Error(where + ": not valid JSON: " + one_line(e.what()));
  } catch (const StopParsing&) {
    return count;
  }
  if (!root.is_object() || !had_frames || !root.contains("frames") || !root["frames"].is_array())
    Context{where}.fail("expected an object {\"frames\": [...]}");
  return count;
}

std::vector<ScriptFrame> parse_script(const std::string& text, const std::string& where, const SceneDesc& scene,
                                      const Camera& start) {
  std::vector<ScriptFrame> frames;
  for_each_script_frame(text, where, scene, start, [&](std::size_t, const ScriptFrame& f) {
    frames.push_back(f);
    return true;
  });
  return frames;
}

std::string read_script(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error(path + ": cannot open script");
  std::stringstream text;
  text << f.rdbuf();
  return text.str();
}

std::vector<ScriptFrame> load_script(const std::string& path, const SceneDesc& scene, const Camera& start) {
  return parse_script(read_script(path), path, scene, start);
}

std::string script_json(const std::vector<ScriptFrame>& log, const SceneDesc& scene) {
  // Floats go out as doubles with round-trip precision, so a replay is bit-exact.
  auto vec = [](const glm::vec3& v) { return json::array({v.x, v.y, v.z}); };
  json frames = json::array();
  for (const ScriptFrame& f : log) {
    if (f.camera)
      frames.push_back({{"camera",
                         {{"eye", vec(f.camera->eye)},
                          {"target", vec(f.camera->target)},
                          {"up", vec(f.camera->up)},
                          {"fov_deg", f.camera->fov_deg}}}});
    if (f.select) frames.push_back({{"select", names_of(*f.select, scene)}});
    // A script moves one name a frame; moving objects one by one gives the same
    // transforms as moving them together.
    if (f.translate)
      for (const std::string& name : names_of(f.translate->objects, scene))
        frames.push_back({{"translate", {{"object", name}, {"by", vec(f.translate->by)}}}});
    if (f.rotate)
      for (const std::string& name : names_of(f.rotate->objects, scene)) {
        json r = {{"object", name}, {"axis", vec(f.rotate->axis)}, {"deg", f.rotate->deg}};
        if (f.rotate->pivot) r["pivot"] = vec(*f.rotate->pivot);
        frames.push_back({{"rotate", r}});
      }
  }
  return json{{"frames", frames}}.dump(1) + "\n";
}

}  // namespace splitray
