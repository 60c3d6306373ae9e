// The window's input scripts: a list of mouse and key events that Controls::handle takes
// one a frame, as it takes a user's.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "interact_node/controls.h"

namespace splitray {

// An input script (--input-script): {"events": [EVENT, ...]}, each one of
//   {"click": [x, y], "shift": true?, "button": "left"|"right"|"middle"?}
//   {"drag": {"from": [x, y], "to": [x, y], "steps": N?, "button": ..., "ctrl": .., "alt": ..}}
//   {"move": [x, y]}   (the pointer, no button: hovering)
//   {"scroll": {"at": [x, y], "dy": notches}}
//   {"key": "p"}  ("escape" for Esc)
//   {"wait": N}   (N frames without input)
// in window pixels. Each entry becomes one or more InputEvents; the window applies one
// a frame, through the same Controls::handle as its mouse and keyboard. Errors name the file.
std::vector<std::optional<InputEvent>> load_input_script(const std::string& path);
std::vector<std::optional<InputEvent>> parse_input_script(const std::string& text, const std::string& where);

}  // namespace splitray
