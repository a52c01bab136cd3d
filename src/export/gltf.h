// glTF 2.0 binary (.glb) export of a layout: the floor as a mesh and one box mesh per
// object (its oriented bounding box), one material per class (class_color), node names
// "<index>_<class>". Written with tinygltf, atomically.
#pragma once

#include <filesystem>

#include "layout/layout.h"

namespace cofs {

void write_glb(const Layout& layout, const std::filesystem::path& path);

}  // namespace cofs
