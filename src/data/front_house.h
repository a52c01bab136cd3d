// A raw 3D-FRONT house JSON and 3D-FUTURE's model_info.json, parsed into what ATISS's
// preprocessing reads of them, and the box of one furniture piece.
//
// House schema (3D-FRONT): furniture[] {uid, jid, valid, ...}; mesh[] {uid, jid, type,
// xyz (flat), faces (flat), uv, normal, ...}; scene.room[] {type, instanceid,
// children[] {ref, pos[3], rot[4] = quaternion (x, y, z, w), scale[3]}}. A child whose
// ref is a furniture uid with valid = true is a piece; one whose ref is a mesh of type
// "Floor" adds that mesh to the room's floor; other children are ignored (as in ATISS).
// The big arrays of non-floor meshes (xyz, faces) and every mesh's uv / normal are
// discarded while parsing, so a house costs little more memory than its floors.
//
// Box of a piece (ATISS ThreedFutureModel): the model's raw_model.obj bounds, scaled,
// rotated and translated by pos. The rotation is read the 3D-FRONT toolbox's way: with
// q = (x, y, z, w), axis = (0, 0, 1) x (y, z, w) = (-z, y, 0), theta = 2 acos(w); ATISS
// only accepts yaw rotations (z = 0), and its yaw is sign(y) * theta wrapped to
// [-pi, pi). Half sizes are |scale| * extent / 2, the centre is the transformed centre
// of the model's bounds. floor_plan_centroid is the centre of the floor vertices' bounds.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "data/obj_bounds.h"

namespace cofs {

struct FrontPiece {
  std::string uid, jid;                   // furniture uid (the child's ref) and 3D-FUTURE model id
  std::array<double, 3> pos{};            // world position
  std::array<double, 4> rot{0, 0, 0, 1};  // quaternion x, y, z, w
  std::array<double, 3> scale{1, 1, 1};
};

struct FrontRoom {
  std::string type;                // 3D-FRONT room type as written, e.g. "MasterBedroom"
  std::string instance_id;         // e.g. "MasterBedroom-28057"
  std::vector<FrontPiece> pieces;  // valid furniture children, in the children's order
  // Floor meshes of the room concatenated, raw xyz (ATISS ignores the child transform of
  // meshes); face indices offset into the concatenation.
  std::vector<std::array<double, 3>> floor_vertices;
  std::vector<std::array<int64_t, 3>> floor_faces;
  // Non-empty: why the room cannot be used, as "<reason>: <detail>" where reason is
  // "scale_out_of_range" (ATISS's parse drops it) or "malformed_room".
  std::string invalid;
};

struct FrontHouse {
  std::string json_path;  // file basename up to the first '.' (ATISS's json_path)
  std::vector<FrontRoom> rooms;
};

// Parses one house; `json_path` is stored as is, `where` prefixes InputErrors (a
// malformed JSON text or top-level structure). Problems inside one room only mark that
// room invalid.
FrontHouse parse_front_house(std::string_view text, const std::string& json_path,
                             const std::string& where);

// model_info.json: model_id -> normalised category ("" when the category is null).
std::map<std::string, std::string> parse_front_model_info(std::string_view text,
                                                          const std::string& where);

struct FrontBox {
  std::array<double, 3> centre{};    // world coordinates
  std::array<double, 3> half{};      // half extents along the local axes
  std::array<double, 3> lo{}, hi{};  // world bounds of the 8 transformed corners
  double yaw = 0;                    // about +y, [-pi, pi)
};

// Throws InputError when the rotation is not a yaw (|z| > 1e-6: ATISS asserts on it).
FrontBox front_piece_box(const FrontPiece& piece, const ObjBounds& model);

// (min + max) / 2 of the vertices; zeros for none.
std::array<double, 3> front_floor_centroid(const std::vector<std::array<double, 3>>& vertices);

}  // namespace cofs
