// The composite (paper section 4.2): the query plus the placed parts, each its own named node,
// in the query's original units and orientation, exported through Assimp (GLB, glTF, OBJ, FBX;
// PLY and STL too). Also the whole "add these suggestions" pipeline: place (or take a given
// transform), optionally remesh, glue and mirror, then collect the composite.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "assembly/glue.h"
#include "assembly/mirror.h"
#include "assembly/place.h"
#include "assembly/remesh.h"
#include "core/mesh.h"

namespace inspire {

// One node of the composite.
struct CompositePart {
  std::string name;                 // node name (unique in the composite)
  Mesh mesh;                        // query's original units
  Vec3 color{0.7f, 0.7f, 0.7f};     // diffuse colour
};

// Query and parts; export_composite writes one node per entry (query first).
struct Composite {
  std::string query_name = "query";
  Mesh query;                       // original units and orientation
  Vec3 query_color{0.2f, 0.75f, 0.3f};
  std::vector<CompositePart> parts;
};

struct CompositeExportResult {
  int nodes = 0;                    // nodes written (1 + parts)
  long long faces = 0;              // faces written in total
  std::string format;               // extension without the dot
};

// Writes the composite; the format follows the extension of `path` (.glb .gltf .obj .fbx .ply
// .stl). Throws InputError for an extension no exporter handles (checked before any work), an
// empty query, duplicate node names, or an unwritable path.
CompositeExportResult export_composite(const Composite& composite, const std::filesystem::path& path);

// True when export_composite handles the extension of `path`.
bool composite_format_supported(const std::filesystem::path& path);

// One suggestion to add.
struct AddPart {
  std::string name;                 // node name, e.g. "suggestion_12.3"
  const Mesh* source_model = nullptr;  // borrowed: the library model, original units
  std::vector<int> part_faces;      // faces of source_model that make the part
  std::optional<Eigen::Matrix4f> transform;  // given (source -> query); else automatic placement
};

struct AssembleOptions {
  PlacementOptions placement;
  bool remesh = false;              // remesh each part to the query's mean edge length
  RemeshOptions remesh_options;
  bool glue = false;                // glue each part to the query
  GlueOptions glue_options;
  bool mirror = false;              // add the mirrored copy of each part off the query's plane
  MirrorOptions mirror_options;
  Vec3 part_color{0.2f, 0.35f, 0.9f};  // the paper's blue added parts
};

// What happened to one added part.
struct AssembledPart {
  std::string name;
  Eigen::Matrix4f transform = Eigen::Matrix4f::Identity();  // source -> query original units
  bool placed_automatically = false;
  PlacementResult placement;        // when placed automatically (transform and part set)
  bool remeshed = false;
  RemeshResult remesh;              // when remeshed (mesh left empty to save memory)
  bool glued = false;
  GlueResult glue;                  // when glued (part left empty)
  bool mirrored = false;            // a mirrored copy was added as node name + "_mirror"
  std::string mirror_reason;        // why not, when mirror was asked and none was added
};

struct AssembleResult {
  Composite composite;
  std::vector<AssembledPart> parts; // one per AddPart, in order
  bool all_confident = true;        // every automatic placement was confident
  double seconds = 0;
};

// Adds every part to `query` (original units). Throws InputError for a null source model, a
// face index outside it, an empty part, duplicate names or a given transform that is not a
// similarity. A low-confidence automatic placement is not an error: the part is still added
// at the best guess and the result says so (all_confident = false, placement.message).
AssembleResult assemble(const Mesh& query, const std::vector<AddPart>& parts, const AssembleOptions& options = {});

}  // namespace inspire
