#include "assembly/composite.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <memory>
#include <set>

#include "assembly/similarity.h"
#include "core/error.h"
#include "io/export_mesh.h"

namespace inspire {
namespace fs = std::filesystem;

bool composite_format_supported(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".glb" || ext == ".gltf" || ext == ".obj" || ext == ".fbx" || ext == ".ply" || ext == ".stl";
}

CompositeExportResult export_composite(const Composite& c, const fs::path& path) {
  if (!composite_format_supported(path))
    throw InputError(path.string() + ": no exporter for extension '" + path.extension().string() +
                     "' (use .glb, .gltf, .obj, .fbx, .ply or .stl)");
  if (c.query.num_faces() == 0) throw InputError(path.string() + ": the composite's query has no faces");
  if (c.query.F.minCoeff() < 0 || c.query.F.maxCoeff() >= c.query.num_vertices() || !c.query.V.allFinite())
    throw InputError(path.string() + ": the query has bad vertex indices or coordinates");
  std::set<std::string> names{c.query_name};
  std::vector<ExportPart> parts;
  parts.push_back({c.query_name, &c.query, c.query_color});
  CompositeExportResult r;
  r.faces = c.query.num_faces();
  for (const CompositePart& p : c.parts) {
    if (!names.insert(p.name).second) throw InputError(path.string() + ": two nodes are named '" + p.name + "'");
    if (p.mesh.num_faces() == 0) throw InputError(path.string() + ": part '" + p.name + "' has no faces");
    if (p.mesh.F.minCoeff() < 0 || p.mesh.F.maxCoeff() >= p.mesh.num_vertices() || !p.mesh.V.allFinite())
      throw InputError(path.string() + ": part '" + p.name + "' has bad vertex indices or coordinates");
    parts.push_back({p.name, &p.mesh, p.color});
    r.faces += p.mesh.num_faces();
  }
  export_meshes(parts, path);  // FBX as ASCII FBX: see io/export_mesh.cpp
  r.nodes = static_cast<int>(parts.size());
  std::string ext = path.extension().string().substr(1);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char ch) { return std::tolower(ch); });
  r.format = ext;
  return r;
}

AssembleResult assemble(const Mesh& query, const std::vector<AddPart>& parts, const AssembleOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  if (query.num_faces() == 0) throw InputError("assemble: the query has no faces");
  AssembleResult res;
  res.composite.query = query;
  std::set<std::string> names{res.composite.query_name};
  for (const AddPart& a : parts) {
    if (!a.source_model) throw InputError("assemble: part '" + a.name + "' has no source model");
    if (a.part_faces.empty()) throw InputError("assemble: part '" + a.name + "' has no faces");
    for (int f : a.part_faces)
      if (f < 0 || f >= a.source_model->num_faces())
        throw InputError("assemble: part '" + a.name + "': face " + std::to_string(f) + " is outside its source model");
    if (!names.insert(a.name).second || !names.insert(a.name + "_mirror").second)
      throw InputError("assemble: two parts are named '" + a.name + "'");
    if (a.transform) decompose_similarity(*a.transform, "transform of part '" + a.name + "'");
  }
  std::unique_ptr<GlueTarget> glue_target;
  if (o.glue) glue_target = std::make_unique<GlueTarget>(query);
  std::optional<SymmetryPlane> plane;
  for (const AddPart& a : parts) {
    AssembledPart ap;
    ap.name = a.name;
    Mesh mesh;
    if (a.transform) {
      ap.transform = *a.transform;
      mesh = transformed_part(*a.source_model, a.part_faces, ap.transform);
    } else {
      ap.placed_automatically = true;
      ap.placement = place_suggestion(query, *a.source_model, a.part_faces, o.placement);
      ap.transform = ap.placement.transform;
      mesh = std::move(ap.placement.part);
      ap.placement.part = Mesh{};
      if (!ap.placement.confident) res.all_confident = false;
    }
    if (o.remesh) {
      ap.remesh = remesh_to_match(mesh, query, o.remesh_options);
      mesh = std::move(ap.remesh.mesh);
      ap.remesh.mesh = Mesh{};
      ap.remeshed = true;
    }
    if (o.glue) {
      ap.glue = glue_target->glue(mesh, o.glue_options);
      mesh = std::move(ap.glue.part);
      ap.glue.part = Mesh{};
      ap.glued = ap.glue.touching;
    }
    mesh.nodes = {a.name};
    mesh.face_node.assign(static_cast<std::size_t>(mesh.num_faces()), 0);
    if (o.mirror) {
      if (!plane) plane = detect_mesh_symmetry(query, o.mirror_options);
      MirrorResult mr = mirror_part(mesh, *plane, o.mirror_options);
      if (mr.offered) {
        ap.mirrored = true;
        mr.mirrored.nodes = {a.name + "_mirror"};
        res.composite.parts.push_back({a.name + "_mirror", std::move(mr.mirrored), o.part_color});
      } else {
        ap.mirror_reason = mr.reason;
      }
    }
    // The original before its mirror copy.
    auto pos = res.composite.parts.end();
    if (ap.mirrored) --pos;
    res.composite.parts.insert(pos, CompositePart{a.name, std::move(mesh), o.part_color});
    res.parts.push_back(std::move(ap));
  }
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace inspire
