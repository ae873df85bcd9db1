#include "server/part_ops.h"

#include <algorithm>
#include <cmath>

#include "assembly/glue.h"
#include "assembly/mirror.h"
#include "assembly/place.h"
#include "assembly/remesh.h"
#include "core/error.h"
#include "io/export_mesh.h"

namespace inspire {

namespace {

Eigen::Matrix4f matrix_of(const Similarity& s) {
  Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
  m.topLeftCorner<3, 3>() *= s.scale;
  m.topRightCorner<3, 1>() = s.translation;
  return m;
}

Eigen::Matrix4f inverse_of(const Similarity& s) {
  Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
  m.topLeftCorner<3, 3>() /= s.scale;
  m.topRightCorner<3, 1>() = -s.translation / s.scale;
  return m;
}

}  // namespace

PartPlacementResult place_part(const PartPlacementInput& in) {
  // The fallback: both shapes live in their own unit cubes, where library models of a class
  // share a frame (the analysis normalizes by bounding box): carry the part from the source's
  // unit cube into the query's.
  PartPlacementResult r;
  r.source_to_query = inverse_of(in.query_to_unit) * matrix_of(in.source_to_unit);
  r.method = "unit-cube";
  // Paper 4.2: align the query with the source model (symmetry variant or 4-PCS, then ICP).
  try {
    const PlacementResult p = place_suggestion(*in.query, *in.source, in.faces);
    if (p.confident) {
      r.source_to_query = p.transform;
      r.method = p.method + " (confidence " + std::to_string(static_cast<int>(p.confidence * 100 + 0.5f)) + "%)";
    } else {
      r.method = "unit-cube (automatic alignment not confident: " + p.message + ")";
    }
  } catch (const InputError& e) {
    r.method = std::string("unit-cube (alignment failed: ") + e.what() + ")";
  }
  return r;
}

PartFinishResult finish_part(const Mesh& part, const Mesh& query, const PartFinishOptions& o) {
  // The order of assembly/composite.h: remesh, glue, mirror.
  PartFinishResult r;
  r.mesh = part;
  if (o.remesh) {
    try {
      r.mesh = remesh_to_match(r.mesh, query).mesh;
    } catch (const InputError& e) {
      r.notes.push_back(std::string("remesh failed: ") + e.what());
    }
  }
  if (o.glue) {
    try {
      const GlueResult g = glue_part(r.mesh, query);
      r.mesh = g.part;
      if (!g.touching) r.notes.push_back("glue: the part does not touch the query; move it closer");
    } catch (const InputError& e) {
      r.notes.push_back(std::string("glue failed: ") + e.what());
    }
  }
  if (o.mirror) {
    try {
      const MirrorResult m = mirror_part(r.mesh, query);
      if (m.offered) {
        r.mesh = concat_meshes({&r.mesh, &m.mirrored}, {"part", "mirror"});
      } else {
        r.notes.push_back("mirror: " + m.reason);
      }
    } catch (const InputError& e) {
      r.notes.push_back(std::string("mirror failed: ") + e.what());
    }
  }
  return r;
}

Mesh concat_meshes(const std::vector<const Mesh*>& meshes, const std::vector<std::string>& names) {
  Mesh out;
  int nv = 0, nf = 0;
  for (const Mesh* m : meshes) nv += m->num_vertices(), nf += m->num_faces();
  out.V.resize(nv, 3);
  out.F.resize(nf, 3);
  int v0 = 0, f0 = 0;
  for (std::size_t k = 0; k < meshes.size(); ++k) {
    const Mesh& m = *meshes[k];
    if (m.num_vertices()) out.V.middleRows(v0, m.num_vertices()) = m.V;
    for (int f = 0; f < m.num_faces(); ++f) out.F.row(f0 + f) = m.F.row(f).array() + v0;
    out.face_node.insert(out.face_node.end(), static_cast<std::size_t>(m.num_faces()), static_cast<int>(k));
    out.nodes.push_back(k < names.size() ? names[k] : "part" + std::to_string(k));
    v0 += m.num_vertices(), f0 += m.num_faces();
  }
  return out;
}

}  // namespace inspire
