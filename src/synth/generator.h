// Deterministic generator of a labeled, part-based 3D model library: the embedded default
// library that `make demo` indexes on a fresh clone without any downloaded data.
//
// Each model is assembled from closed parametric parts (synth/primitives.h) with randomized
// proportions, part presence, counts and placement, and is written in exactly the layout of
// the Labeled PSB in ../shared/data:
//   <out_dir>/<Class>/<id>.off           OFF, triangles only
//   <out_dir>/<Class>/<id>_labels.txt    pairs of lines: label name, then the 1-based indices
//                                        of its faces; every face carries exactly one label
//   <out_dir>/<Class>/<id>_seg/0.seg     (optional) one line per face: 0-based part instance
// Parts intersect each other (a soup, like the real data); each face belongs to one part.
// Models are in a y-up frame, front towards +z, left/right symmetric about x = 0 where the
// real object is; units are roughly metres. Ids are unique over the library (as in the LPSB):
// id = class_position * models_per_class + index + 1.
//
// Classes (label names follow the LPSB where the class exists there):
//   Airplane  body, wing, stabilizer, rudder, engine (0, 2 or 4 engines)
//   Spaceship hull, fin, thruster, cockpit, antenna
//   FourLeg   torso, head, neck, leg, tail, earhorn
//   Chair     support, backsupport, leg, arm
//   Table     support, leg, apron, foot, stretcher
//   Lamp      base, pole, arm, shade
//   Vehicle   body, cabin, wheel, spoiler
// Same options -> byte-identical files. Thread-safe (no shared state).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace inspire {

struct GenerateLibraryOptions {
  int models_per_class = 18;         // models written per class (>= 1)
  std::uint64_t seed = 2010;         // master seed: same seed and options, byte-identical files
  std::vector<std::string> classes;  // subset of generator_classes() to write; empty = all
  bool write_segmentations = true;   // also write <id>_seg/0.seg (one segment per part instance)
};

struct GeneratedModelInfo {
  std::string class_name;             // e.g. "Airplane"
  int id = 0;                         // file stem, unique over the library
  std::filesystem::path off_path;     // <out_dir>/<Class>/<id>.off
  std::filesystem::path labels_path;  // <out_dir>/<Class>/<id>_labels.txt
  int num_vertices = 0;
  int num_faces = 0;
  std::vector<std::string> labels;    // distinct labels in order of first appearance
};

struct GenerateLibraryResult {
  std::vector<GeneratedModelInfo> models;  // in class order, then index order
  int num_classes = 0;                     // classes written
  long long total_faces = 0;               // over all models
  double seconds = 0.0;                    // wall time of generation and writing
};

// Names of the classes the generator knows, in library order.
std::vector<std::string> generator_classes();

// Writes options.models_per_class models of each selected class under out_dir (created when
// missing; existing files of the same names are overwritten, nothing else is touched).
// Throws InputError for an unknown class name, models_per_class < 1, or an out_dir that
// cannot be created or written.
GenerateLibraryResult generate_library(const std::filesystem::path& out_dir,
                                       const GenerateLibraryOptions& options = {});

// One model: the `index`-th (0-based) model of `class_name` for `seed`, exactly the mesh that
// generate_library writes for it. Mesh::nodes are the part instances (e.g. "wing_left") and
// face_node maps faces to them. When face_labels is non-null it receives one label per face.
// Throws InputError for an unknown class or a negative index.
Mesh generate_model(const std::string& class_name, int index, std::uint64_t seed,
                    std::vector<std::string>* face_labels = nullptr);

}  // namespace inspire
