// What a scene file leaves out, decided for the user who opens it with no flags: a camera
// that frames the model, lights when the file has none, a neutral background
// (docs/scene_formats.md, "Defaults"). Both nodes apply the same look to the same file,
// so they load the same scene.
#pragma once

#include <string>

#include "core/scene_desc.h"

namespace splitray {

// auto: the file's lights if it has any, else the rig; file: the file's (maybe none);
// rig: key, fill and rim placed from the scene's camera; headlight: a point light at the eye.
enum class LightsMode { Auto, File, Rig, Headlight };
// The scene's up axis: glTF defines +Y; OBJ files from CAD and DCC tools are often +Z.
enum class UpAxis { Y, Z };
// Where a framing camera looks from: the model's front (+Z with Y up, -Y with Z up), its
// back, its left and right, straight down, or the three-quarter view from above.
enum class ViewPreset { Front, Back, Left, Right, Top, Iso };

// auto: a ground under a model whose file sets no background (as the defaults decide,
// docs/scene_formats.md "Ground"); on, off: always, never.
enum class GroundMode { Auto, On, Off };

struct Look {
  LightsMode lights = LightsMode::Auto;
  UpAxis up = UpAxis::Y;
  GroundMode ground = GroundMode::Auto;
};

// Parse the command-line words; throw splitray::Error naming the choices.
LightsMode parse_lights_mode(const std::string& word);
UpAxis parse_up_axis(const std::string& word);
ViewPreset parse_view_preset(const std::string& word);
GroundMode parse_ground_mode(const std::string& word);
const char* ground_mode_name(GroundMode mode);
const char* lights_mode_name(LightsMode mode);
// Where the format leaves the up axis open (OBJ): which one was taken and how to turn it,
// for the still's line and the window's overlay ("up y (the file does not say; --up z
// turns it)"); "" where the file defines it.
std::string up_axis_note(const SceneDesc& scene);
// The help of --lights and --up, which every binary that loads a scene takes alike.
const char* look_usage();

// The elevation and azimuth of the three-quarter view (ViewPreset::Iso), in degrees.
inline constexpr float kIsoElevationDeg = 30.0f;
inline constexpr float kIsoAzimuthDeg = 45.0f;  // from the front towards the right
// The field of view of a framing camera, vertical, in degrees.
inline constexpr float kFramingFovDeg = 45.0f;
// How much wider than the bounding box's image the framed image is (5 %).
inline constexpr float kFramingMargin = 1.05f;

// A camera with vertical field of view fov_deg that sees the whole bounding box of
// `bounds` at the image's aspect (width / height), from the direction of `view`: the box's
// image centred and filling the image but for the margin on its tighter side.
Camera frame_view(const Bounds& bounds, UpAxis up, ViewPreset view, float aspect, float fov_deg = kFramingFovDeg);

// Fills in what the file did not give: the camera (frame_view, Iso, at aspect 16:9) when
// !camera_given, a grey gradient sky when !background_given, and the lights per `look`.
// Sets scene.lighting to what is in use, and scene.up_assumed where !up_given. Then lays
// the ground per `look.ground`: a matte square under the model's bounds, at its lowest
// point along the up axis, an object of R like any other (ObjectDesc::ground).
void apply_look(SceneDesc& scene, const Look& look);

}  // namespace splitray
