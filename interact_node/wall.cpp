#include "interact_node/wall.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/camera.h"
#include "core/error.h"

namespace splitray {

const char* stereo_mode_name(StereoMode mode) {
  switch (mode) {
    case StereoMode::Passive:
      return "passive";
    case StereoMode::SideBySide:
      return "side-by-side";
    case StereoMode::TopBottom:
      return "top-bottom";
    case StereoMode::QuadBuffer:
      return "quad-buffer";
  }
  return "passive";
}

namespace {

using nlohmann::json;

glm::vec3 vec3_at(const json& obj, const char* key, const std::string& where) {
  const auto it = obj.find(key);
  if (it == obj.end()) throw Error(where + ": missing '" + key + "'");
  if (!it->is_array() || it->size() != 3) throw Error(where + ": '" + key + "' must be an array of 3 numbers");
  glm::vec3 v;
  for (int i = 0; i < 3; ++i) {
    if (!(*it)[i].is_number()) throw Error(where + ": '" + key + "' must be an array of 3 numbers");
    v[i] = (*it)[i].get<float>();
    if (!std::isfinite(v[i])) throw Error(where + ": '" + key + "' is not finite");
  }
  return v;
}

void only_keys(const json& obj, std::initializer_list<const char*> keys, const std::string& where) {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    bool known = false;
    for (const char* k : keys) known |= it.key() == k;
    if (!known) throw Error(where + ": unknown key '" + it.key() + "'");
  }
}

}  // namespace

WallConfig parse_wall(const std::string& text, const std::string& where) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::exception& e) {
    throw Error(where + ": not valid JSON: " + one_line(e.what()));
  }
  if (!root.is_object()) throw Error(where + ": expected an object with \"screens\"");
  only_keys(root, {"size", "stereo", "head", "screens", "tracker"}, where);
  WallConfig w;
  if (root.contains("size")) {
    const json& s = root["size"];
    if (!s.is_array() || s.size() != 2 || !s[0].is_number_integer() || !s[1].is_number_integer() ||
        s[0].get<long>() < 1 || s[1].get<long>() < 1 || s[0].get<long>() > kMaxImageSide ||
        s[1].get<long>() > kMaxImageSide)
      throw Error(where + ": 'size' must be [width, height], each 1.." + std::to_string(kMaxImageSide));
    w.width = s[0].get<int>();
    w.height = s[1].get<int>();
  }
  if (root.contains("stereo")) {
    const json& s = root["stereo"];
    if (!s.is_object()) throw Error(where + ": 'stereo' must be an object");
    only_keys(s, {"eye_separation"}, where + ": stereo");
    w.stereo = true;
    if (s.contains("eye_separation")) {
      if (!s["eye_separation"].is_number() || !(s["eye_separation"].get<float>() > 0.0f))
        throw Error(where + ": 'eye_separation' must be a positive number");
      w.eye_separation = s["eye_separation"].get<float>();
    }
  }
  if (root.contains("head")) {
    const json& h = root["head"];
    if (!h.is_object()) throw Error(where + ": 'head' must be an object");
    only_keys(h, {"position", "right"}, where + ": head");
    w.head.position = vec3_at(h, "position", where + ": head");
    if (h.contains("right")) {
      const glm::vec3 r = vec3_at(h, "right", where + ": head");
      if (!(glm::length(r) > 0.0f)) throw Error(where + ": head: 'right' must not be zero");
      w.head.right = glm::normalize(r);
    }
  }
  if (root.contains("tracker")) {
    const json& t = root["tracker"];
    if (!t.is_object()) throw Error(where + ": 'tracker' must be an object");
    only_keys(t, {"to_room"}, where + ": tracker");
    if (t.contains("to_room")) {
      const json& m = t["to_room"];
      if (!m.is_array() || m.size() != 16) throw Error(where + ": tracker: 'to_room' must be 16 numbers, column-major");
      for (int i = 0; i < 16; ++i) {
        if (!m[static_cast<std::size_t>(i)].is_number() || !std::isfinite(m[static_cast<std::size_t>(i)].get<float>()))
          throw Error(where + ": tracker: 'to_room' must be 16 finite numbers");
        w.tracker_to_room[i / 4][i % 4] = m[static_cast<std::size_t>(i)].get<float>();
      }
    }
  }
  if (!root.contains("screens") || !root["screens"].is_array() || root["screens"].empty())
    throw Error(where + ": 'screens' must be a list of at least one screen");
  for (std::size_t i = 0; i < root["screens"].size(); ++i) {
    const json& s = root["screens"][i];
    const std::string at = where + ": screen " + std::to_string(i);
    if (!s.is_object()) throw Error(at + ": must be an object");
    only_keys(s, {"name", "lower_left", "lower_right", "upper_left", "monitor", "stereo"}, at);
    if (!s.contains("name") || !s["name"].is_string() || s["name"].get<std::string>().empty())
      throw Error(at + ": needs a 'name'");
    WallScreen screen{s["name"].get<std::string>(),
                      {vec3_at(s, "lower_left", at), vec3_at(s, "lower_right", at), vec3_at(s, "upper_left", at)}};
    if (s.contains("monitor")) {
      const json& m = s["monitor"];
      if (m.is_number_integer() && m.get<long>() >= 0)
        screen.monitor = std::to_string(m.get<long>());
      else if (m.is_string() && !m.get<std::string>().empty())
        screen.monitor = m.get<std::string>();
      else
        throw Error(at + ": 'monitor' must be a monitor's name or its index (0, 1, ...)");
    }
    if (s.contains("stereo")) {
      const std::string mode = s["stereo"].is_string() ? s["stereo"].get<std::string>() : "";
      bool known = false;
      for (StereoMode m : {StereoMode::Passive, StereoMode::SideBySide, StereoMode::TopBottom, StereoMode::QuadBuffer})
        if (mode == stereo_mode_name(m)) screen.stereo = m, known = true;
      if (!known)
        throw Error(at + ": 'stereo' must be \"passive\", \"side-by-side\", \"top-bottom\" or \"quad-buffer\"");
      if (!root.contains("stereo")) throw Error(at + ": 'stereo' needs the wall's \"stereo\" (its eye separation)");
    }
    for (const WallScreen& other : w.screens)
      if (other.name == screen.name) throw Error(at + ": a second screen named '" + screen.name + "'");
    // A screen the head's starting position cannot look through is a typo in a corner.
    if (const std::string p = camera_problem({.eye = w.head.position, .screen = screen.screen}); !p.empty())
      throw Error(at + " ('" + screen.name + "'): seen from the head, the view " + p);
    w.screens.push_back(std::move(screen));
  }
  return w;
}

WallConfig load_wall(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error(path + ": cannot open the wall file");
  std::stringstream text;
  text << f.rdbuf();
  return parse_wall(text.str(), path);
}

std::vector<WallView> wall_views(const WallConfig& wall) {
  std::vector<WallView> views;
  for (std::size_t s = 0; s < wall.screens.size(); ++s) {
    const std::string& name = wall.screens[s].name;
    if (!wall.stereo) {
      views.push_back({static_cast<std::uint32_t>(views.size()), name, static_cast<int>(s), 0});
      continue;
    }
    views.push_back({static_cast<std::uint32_t>(views.size()), name + ".left", static_cast<int>(s), -1});
    views.push_back({static_cast<std::uint32_t>(views.size()), name + ".right", static_cast<int>(s), 1});
  }
  return views;
}

WallOutput find_output(const WallConfig& wall, const std::string& name) {
  const std::vector<WallView> views = wall_views(wall);
  for (std::size_t s = 0; s < wall.screens.size(); ++s) {
    const WallScreen& screen = wall.screens[s];
    if (!wall.stereo || screen.stereo == StereoMode::Passive || screen.name != name) continue;
    WallOutput out{name, {}, static_cast<int>(s), screen.stereo};
    for (const WallView& v : views)
      if (v.screen == static_cast<int>(s)) out.views.push_back(v);
    return out;
  }
  std::string names;
  for (const WallView& v : views) {
    if (v.name == name) return {name, {v}, v.screen, StereoMode::Passive};
    names += (names.empty() ? "" : ", ") + v.name;
  }
  for (const WallScreen& screen : wall.screens)
    if (wall.stereo && screen.stereo != StereoMode::Passive) names += ", " + screen.name + " (both eyes)";
  throw Error("no wall view '" + name + "' (the wall has: " + names + ")");
}

Camera view_camera(const WallConfig& wall, const WallView& view, const HeadPose& head) {
  Camera c;
  c.eye = head.position + (0.5f * wall.eye_separation * static_cast<float>(view.eye)) * head.right;
  c.screen = wall.screens.at(static_cast<std::size_t>(view.screen)).screen;
  return c;
}

}  // namespace splitray
