// The camera: SCENE.camera.json beside the scene, or --camera (README.md, 'File formats').
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "geometry/vec.h"

namespace penumbra {

struct CameraSpec {
  Vec3 eye{0, 0, 1};
  Vec3 look_at{0, 0, 0};
  Vec3 up{0, 1, 0};
  double fov_y_deg = 45;
  int width = 512;
  int height = 512;
};

/// Reads {"eye":[x,y,z], "look_at":[x,y,z], "up":[x,y,z], "fov_y_deg":f,
/// "width":w, "height":h}. Throws InputError naming the file (and line) on
/// malformed JSON, missing or non-finite fields, a degenerate view.
CameraSpec load_camera(const std::string& path);
CameraSpec parse_camera(const std::string& text, const std::string& path_for_errors);
/// A camera file with one camera, or a JSON list of them (a walkthrough's
/// frames); errors in a list name the camera ("camera 3 of 40: ...").
std::vector<CameraSpec> load_cameras(const std::string& path);
std::vector<CameraSpec> parse_cameras(const std::string& text, const std::string& path_for_errors);

/// SCENE.camera.json beside SCENE.obj (also accepts SCENE.ply for re-renders:
/// SCENE is the path without its extension). Empty when absent.
std::optional<std::string> camera_beside(const std::string& scene_path);

}  // namespace penumbra
