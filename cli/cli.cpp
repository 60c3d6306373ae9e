#include "cli/cli.h"

#include <algorithm>
#include <charconv>
#include <ostream>
#include <vector>

#include "core/camera.h"
#include "core/error.h"
#include "core/names.h"
#include "core/shading.h"

namespace splitray::cli {

namespace {

// CLI11's messages, made one line and named after the binary's option where they are not.
std::string one_line(std::string s) {
  std::replace(s.begin(), s.end(), '\n', ' ');
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

constexpr std::size_t kHelpColumn = 25, kHelpWidth = 90;

// `text` broken into lines of at most `width` characters, the lines after the first
// indented by `indent` spaces.
std::string wrap(const std::string& text, std::size_t width, std::size_t indent) {
  std::string out, line;
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t end = text.find(' ', start);
    if (end == std::string::npos) end = text.size();
    const std::string word = text.substr(start, end - start);
    if (!line.empty() && line.size() + 1 + word.size() > width) {
      out += line + "\n" + std::string(indent, ' ');
      line.clear();
    }
    line += (line.empty() ? "" : " ") + word;
    start = end + 1;
  }
  return out + line;
}

// Each option as "--name TYPE", then its help, its range and its default, wrapped.
class Formatter : public CLI::Formatter {
 public:
  Formatter() { column_width(kHelpColumn); }
  std::string make_option_opts(const CLI::Option* opt) const override {
    if (opt->get_type_size() == 0) return "";
    const std::string type = opt->get_type_name();
    return " " + type.substr(0, type.find(':'));
  }
  std::string make_option_desc(const CLI::Option* opt) const override {
    std::string desc = opt->get_description();
    const std::string type = opt->get_type_name();
    // A range check's own words ("INT in [0 - 16]"), where the type does not list the values.
    if (const auto colon = type.find(':'); colon != std::string::npos && type.find('|') == std::string::npos) {
      const std::string check = type.substr(colon + 1);
      // "[0 - 16]" as "0..16".
      if (const auto in = check.find(" in ["); in != std::string::npos) {
        std::string range = check.substr(in + 5, check.size() - in - 6);
        if (const auto dash = range.find(" - "); dash != std::string::npos) range.replace(dash, 3, "..");
        desc += " (" + range + ")";
      }
    }
    if (opt->get_type_size() != 0 && !opt->get_default_str().empty())
      desc += " (default: " + opt->get_default_str() + ")";
    return wrap(desc, kHelpWidth - kHelpColumn, 0);  // format_help indents what follows a newline
  }
  std::string make_description(const CLI::App* app) const override {
    return wrap(app->get_description(), kHelpWidth, 0) + "\n\n";
  }
};

}  // namespace

void configure(CLI::App& app) {
  // A repeated option takes its last value, as most tools do (--curve-allow collects them all).
  app.option_defaults()->always_capture_default()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.formatter(std::make_shared<Formatter>());
  app.allow_extras();  // told apart below, with the nearest option
}

std::string nearest_option(const CLI::App& app, const std::string& word) {
  std::vector<std::string> flags;
  for (const CLI::Option* o : app.get_options())
    for (const std::string& name : o->get_lnames()) flags.push_back("--" + name);
  return nearest_name(word.substr(0, word.find('=')), flags);
}

bool parse(CLI::App& app, int argc, const char* const* argv, std::ostream& out) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    out << app.help();
    return false;
  } catch (const CLI::ParseError& e) {
    throw Error(one_line(e.what()) + " (see --help)");
  }
  const std::vector<std::string> rest = app.remaining();
  if (!rest.empty()) {
    const std::string& word = rest.front();
    if (word.rfind("-", 0) != 0) throw Error("unexpected argument '" + word + "' (see --help)");
    const std::string near = nearest_option(app, word);
    throw Error("unknown option '" + word + "'" + (near.empty() ? "" : "; did you mean " + near + "?") +
                " (see --help)");
  }
  return true;
}

CLI::Option* add_size(CLI::App& app, int& width, int& height) {
  return app
      .add_option_function<std::string>(
          "--size",
          [&width, &height](const std::string& s) {
            const auto x = s.find('x');
            auto side = [&](std::string_view t) {
              int v = 0;
              const auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
              if (ec != std::errc() || p != t.data() + t.size() || v < 1 || v > kMaxImageSide)
                throw CLI::ValidationError("--size", "expects WxH, each 1.." + std::to_string(kMaxImageSide) +
                                                         ", e.g. 1280x720, got '" + s + "'");
              return v;
            };
            if (x == std::string::npos)
              throw CLI::ValidationError("--size", "expects WxH, e.g. 1280x720, got '" + s + "'");
            width = side(std::string_view(s).substr(0, x));
            height = side(std::string_view(s).substr(x + 1));
          },
          "image size in pixels")
      ->type_name("WxH")
      ->default_str(std::to_string(width) + "x" + std::to_string(height));
}

CLI::Option* add_depth(CLI::App& app, int& depth) {
  return app
      .add_option("--depth", depth,
                  "ray depth: 0 = primary and shadow rays only, 1 = plus first-order reflection and "
                  "refraction, 3 = glass in a mirror")
      ->type_name("D")
      ->check(CLI::Range(0, kMaxDepth));
}

CLI::Option* add_threads(CLI::App& app, int& threads) {
  return app.add_option("--threads", threads, "worker threads (0: all cores)")->type_name("N")->check(CLI::Range(0, 1024));
}

CLI::Option* add_curve_allow(CLI::App& app, std::vector<std::string>& files, const std::string& peers) {
  return app
      .add_option("--curve-allow", files,
                  "with --curve-keys: let in only " + peers +
                      " whose public key files are given (repeat the option); others are refused and the refusal "
                      "logged (none given: any peer that knows this node's public key)")
      ->type_name("FILE")
      ->take_all()
      ->default_str("");
}

void add_look(CLI::App& app, Look& look) {
  app.add_option_function<std::string>(
         "--lights", [&look](const std::string& v) { look.lights = parse_lights_mode(v); },
         "auto: the file's lights, or the rig when it has none; file: the file's only; rig: key, fill and rim "
         "placed from the scene's camera; headlight: one light at the eye, following it")
      ->type_name("MODE")
      ->default_str(lights_mode_name(look.lights));
  app.add_option_function<std::string>(
         "--up", [&look](const std::string& v) { look.up = parse_up_axis(v); },
         "the scene's up axis where the file has no camera (y as glTF defines; OBJ files are often z-up)")
      ->type_name("y|z")
      ->default_str(look.up == UpAxis::Z ? "z" : "y");
  app.add_option_function<std::string>(
         "--ground", [&look](const std::string& v) { look.ground = parse_ground_mode(v); },
         "auto: a matte ground under a model whose file sets no background (any glTF or OBJ file; not the "
         "built-in scenes); on, off: always, never")
      ->type_name("auto|on|off")
      ->default_str(ground_mode_name(look.ground));
}

}  // namespace splitray::cli
