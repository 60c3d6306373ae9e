#include "interact_node/input_script.h"

#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/error.h"

namespace splitray {

namespace {

using nlohmann::json;

struct Where {
  std::string where;
  [[noreturn]] void fail(const std::string& what) const { throw Error(where + ": " + what); }
};

glm::vec2 vec2_of(const Where& w, const json& j, const char* key) {
  if (!j.is_array() || j.size() != 2 || !j[0].is_number() || !j[1].is_number())
    w.fail(std::string("'") + key + "' must be [x, y]");
  return {j[0].get<float>(), j[1].get<float>()};
}

MouseButton button_of(const Where& w, const json& e) {
  if (!e.contains("button")) return MouseButton::Left;
  const std::string b = e["button"].is_string() ? e["button"].get<std::string>() : "";
  if (b == "left") return MouseButton::Left;
  if (b == "right") return MouseButton::Right;
  if (b == "middle") return MouseButton::Middle;
  w.fail("'button' must be left, right or middle");
}

Modifiers mods_of(const json& e) {
  Modifiers m;
  m.shift = e.value("shift", false);
  m.ctrl = e.value("ctrl", false);
  m.alt = e.value("alt", false);
  return m;
}

}  // namespace

std::vector<std::optional<InputEvent>> parse_input_script(const std::string& text, const std::string& where) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::exception& e) {
    throw Error(where + ": not valid JSON: " + one_line(e.what()));
  }
  if (!root.is_object() || !root.contains("events") || !root["events"].is_array())
    throw Error(where + ": expected an object {\"events\": [...]}");
  std::vector<std::optional<InputEvent>> out;
  for (std::size_t i = 0; i < root["events"].size(); ++i) {
    const json& e = root["events"][i];
    const Where w{where + ": event " + std::to_string(i)};
    if (!e.is_object() || e.size() == 0) w.fail("an event must be an object");
    InputEvent ev;
    if (e.contains("click")) {
      ev.pos = vec2_of(w, e["click"], "click");
      ev.button = button_of(w, e);
      ev.mods = mods_of(e);
      ev.kind = InputEvent::Kind::Move;
      out.push_back(ev);
      ev.kind = InputEvent::Kind::Press;
      out.push_back(ev);
      ev.kind = InputEvent::Kind::Release;
      out.push_back(ev);
    } else if (e.contains("drag")) {
      const json& d = e["drag"];
      if (!d.is_object()) w.fail("'drag' must be an object");
      const glm::vec2 from = vec2_of(w, d.contains("from") ? d["from"] : json(), "from");
      const glm::vec2 to = vec2_of(w, d.contains("to") ? d["to"] : json(), "to");
      const int steps = d.value("steps", 4);
      if (steps < 1 || steps > 1000) w.fail("'steps' must be in 1..1000");
      ev.button = button_of(w, d);
      ev.mods = mods_of(d);
      ev.pos = from;
      ev.kind = InputEvent::Kind::Move;
      out.push_back(ev);
      ev.kind = InputEvent::Kind::Press;
      out.push_back(ev);
      ev.kind = InputEvent::Kind::Move;
      for (int s = 1; s <= steps; ++s) {
        // Whole pixels, as a real pointer reports them.
        ev.pos = glm::round(from + (to - from) * (static_cast<float>(s) / static_cast<float>(steps)));
        out.push_back(ev);
      }
      ev.kind = InputEvent::Kind::Release;
      out.push_back(ev);
    } else if (e.contains("move")) {
      ev.pos = vec2_of(w, e["move"], "move");
      ev.kind = InputEvent::Kind::Move;
      out.push_back(ev);
    } else if (e.contains("scroll")) {
      const json& s = e["scroll"];
      if (!s.is_object() || !s.contains("dy") || !s["dy"].is_number())
        w.fail("'scroll' needs {\"at\", \"dy\"}");
      ev.kind = InputEvent::Kind::Scroll;
      ev.pos = vec2_of(w, s.contains("at") ? s["at"] : json(), "at");
      ev.scroll = s["dy"].get<float>();
      out.push_back(ev);
    } else if (e.contains("key")) {
      const std::string k = e["key"].is_string() ? e["key"].get<std::string>() : "";
      ev.kind = InputEvent::Kind::Key;
      if (k == "escape")
        ev.key = kEscape;
      else if (k.size() == 1 && std::isalpha(static_cast<unsigned char>(k[0])))
        ev.key = static_cast<char>(std::tolower(static_cast<unsigned char>(k[0])));
      else
        w.fail("'key' must be one letter or \"escape\"");
      out.push_back(ev);
    } else if (e.contains("wait")) {
      if (!e["wait"].is_number_integer() || e["wait"].get<int>() < 0 || e["wait"].get<int>() > 100000)
        w.fail("'wait' must be a number of frames");
      for (int n = e["wait"].get<int>(); n > 0; --n) out.emplace_back(std::nullopt);
    } else {
      w.fail("unknown event (click, move, drag, scroll, key or wait)");
    }
  }
  return out;
}

std::vector<std::optional<InputEvent>> load_input_script(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error(path + ": cannot open the input script");
  std::stringstream text;
  text << f.rdbuf();
  return parse_input_script(text.str(), path);
}

}  // namespace splitray
