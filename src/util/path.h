// File names: the extension that chooses a file's format.
#pragma once

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <string>

namespace penumbra {

/// The extension of `path` with its dot, in lower case ("LIT.GLB" -> ".glb";
/// "" when there is none).
inline std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return ext;
}

}  // namespace penumbra
