#include "interact_node/script_report.h"

#include "core/error.h"

namespace splitray {

namespace {

// `value` as dump(2) would show it `levels` deep inside a document.
std::string indented(const nlohmann::json& value, int levels) {
  std::string text = value.dump(2);
  const std::string pad(static_cast<std::size_t>(2 * levels), ' ');
  std::string out;
  out.reserve(text.size() + 64);
  for (char c : text) {
    out += c;
    if (c == '\n') out += pad;
  }
  return out;
}

void write_members(AtomicFile& file, const nlohmann::json& members, bool& first) {
  if (!members.is_object()) throw Error("a report's members must be a JSON object");
  for (auto it = members.begin(); it != members.end(); ++it) {
    file.write(first ? "\n  " : ",\n  ");
    first = false;
    file.write(nlohmann::json(it.key()).dump() + ": " + indented(it.value(), 1));
  }
}

}  // namespace

ScriptReport::ScriptReport(const std::string& path, const nlohmann::json& head) : file_(path) {
  file_.write("{");
  bool first = true;
  write_members(file_, head, first);
  file_.write(first ? "\n  \"frames\": [" : ",\n  \"frames\": [");
}

void ScriptReport::add_frame(const nlohmann::json& frame) {
  if (const auto mode = frame.find("mode"); mode != frame.end() && mode->is_string()) ++modes_[mode->get<std::string>()];
  file_.write(frames_++ == 0 ? "\n    " : ",\n    ");
  file_.write(indented(frame, 2));
}

void ScriptReport::finish(const nlohmann::json& tail) {
  file_.write(frames_ == 0 ? "]" : "\n  ]");
  bool first = false;
  write_members(file_, tail, first);
  file_.write("\n}\n");
  file_.commit();
}

std::string ScriptReport::modes() const {
  std::string out;
  for (const auto& [mode, n] : modes_) out += (out.empty() ? "" : ", ") + mode + " " + std::to_string(n);
  return out;
}

nlohmann::json rays_json(const RayCounts& c) {
  return {{"primary", c.primary}, {"reflected", c.reflected}, {"refracted", c.refracted}, {"shadow", c.shadow}};
}

}  // namespace splitray
