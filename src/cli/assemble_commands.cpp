// inspire assemble: place suggestions on a query mesh (optionally glued, remeshed, mirrored) and
// export the composite in the query's original units.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <optional>

#include "assembly/composite.h"
#include "assembly/similarity.h"
#include "assembly/suggestion_part.h"
#include "cli/subcommands.h"
#include "core/error.h"
#include "core/printable.h"
#include "io/load_mesh.h"
#include "library/store.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

struct AssembleArgs {
  std::string mesh, library, out;
  std::vector<std::string> add, transforms;
  bool glue = false, remesh = false, mirror = false, json = false;
  std::uint64_t seed = 1;
};

nlohmann::json transform_json(const Eigen::Matrix4f& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  return rows;
}

// Everything that can be checked without work: the output format, one transform per part
// (or none), the ids. Returns the given transforms (none for 'auto').
std::vector<std::optional<Eigen::Matrix4f>> checked_transforms(const AssembleArgs& a) {
  if (!composite_format_supported(a.out))
    throw InputError(a.out + ": no exporter for extension '" + fs::path(a.out).extension().string() +
                     "' (use .glb, .gltf, .obj, .fbx, .ply or .stl)");
  if (a.add.empty()) throw InputError("--add: give at least one suggestion id");
  if (!a.transforms.empty() && a.transforms.size() != a.add.size())
    throw InputError("--transform: give one per --add (in the same order; 'auto' for automatic placement), got " +
                     std::to_string(a.transforms.size()) + " for " + std::to_string(a.add.size()) + " parts");
  std::vector<std::optional<Eigen::Matrix4f>> given(a.add.size());
  for (std::size_t i = 0; i < a.transforms.size(); ++i)
    if (a.transforms[i] != "auto")
      given[i] = parse_transform(a.transforms[i], "--transform for " + a.add[i]);
  for (const std::string& id : a.add) split_suggestion_id(id);
  return given;
}

// One part of the JSON report: its placement (with the candidates when automatic), glue,
// remesh and mirror figures as asked for.
nlohmann::json part_report(const AssembleArgs& a, const SuggestionPart& source, const AssembledPart& p) {
  nlohmann::json j = {{"id", source.id},
                      {"node", p.name},
                      {"model", source.record.path},
                      {"faces", source.faces.size()},
                      {"transform", transform_json(p.transform)},
                      {"placement", p.placed_automatically ? "automatic" : "given"}};
  if (p.placed_automatically) {
    const PlacementResult& pl = p.placement;
    nlohmann::json cands = nlohmann::json::array();
    for (const auto& c : pl.candidates)
      cands.push_back({{"transform", transform_json(c.transform)}, {"confidence", c.confidence}, {"rms", c.rms},
                       {"method", c.method}});
    j["confidence"] = pl.confidence;
    j["confident"] = pl.confident;
    j["ambiguous"] = pl.ambiguous;
    j["method"] = pl.method;
    j["candidates"] = cands;
    j["seconds"] = pl.seconds;
    if (!pl.message.empty()) j["message"] = pl.message;
  }
  if (a.glue)
    j["glue"] = {{"touching", p.glue.touching}, {"moved_vertices", p.glue.moved_vertices},
                 {"gap_before", p.glue.gap_before}, {"gap_after", p.glue.gap_after},
                 {"flipped_faces", p.glue.flipped_faces}, {"ms", 1e3 * p.glue.seconds}};
  if (a.remesh)
    j["remesh"] = {{"target_edge_length", p.remesh.target_edge_length}, {"mean_edge_before", p.remesh.mean_edge_before},
                   {"mean_edge_after", p.remesh.mean_edge_after}, {"ms", 1e3 * p.remesh.seconds}};
  if (a.mirror) {
    j["mirrored"] = p.mirrored;
    if (!p.mirrored) j["mirror_reason"] = p.mirror_reason;
  }
  return j;
}

// A line per part (node, placement, confidence, mirror), then the file written.
void print_summary(const nlohmann::json& parts, const AssembleArgs& a, const CompositeExportResult& e, double seconds) {
  for (const auto& j : parts) {
    std::printf("%-24s %-9s", j["node"].get<std::string>().c_str(), j["placement"].get<std::string>().c_str());
    if (j.contains("confidence"))
      std::printf(" confidence %.2f%s%s", j["confidence"].get<double>(), j["confident"].get<bool>() ? "" : " (LOW)",
                  j["ambiguous"].get<bool>() ? " (ambiguous)" : "");
    if (j.contains("mirrored") && j["mirrored"].get<bool>()) std::printf(" + mirrored copy");
    std::printf("\n");
  }
  std::printf("wrote %s: %d nodes, %lld faces (%.2f s)\n", a.out.c_str(), e.nodes, e.faces, seconds);
}

int run_assemble(const AssembleArgs& a) {
  const std::vector<std::optional<Eigen::Matrix4f>> given = checked_transforms(a);
  LibraryStore store = LibraryStore::open(a.library, OpenMode::kReadOnly);
  const Mesh query = load_mesh(a.mesh).mesh;
  std::vector<SuggestionPart> sources;
  sources.reserve(a.add.size());
  for (const std::string& id : a.add) sources.push_back(load_suggestion_part(store, id));

  std::vector<AddPart> parts;
  std::map<std::string, int> seen;
  for (std::size_t i = 0; i < sources.size(); ++i) {
    std::string name = "suggestion_" + sources[i].id;
    if (const int n = ++seen[name]; n > 1) name += "_" + std::to_string(n);
    parts.push_back({name, &sources[i].model, sources[i].faces, given[i]});
  }
  AssembleOptions o;
  o.glue = a.glue;
  o.remesh = a.remesh;
  o.mirror = a.mirror;
  o.placement.seed = a.seed;
  const AssembleResult r = assemble(query, parts, o);
  const CompositeExportResult e = export_composite(r.composite, a.out);

  nlohmann::json list = nlohmann::json::array();
  for (std::size_t i = 0; i < r.parts.size(); ++i) list.push_back(part_report(a, sources[i], r.parts[i]));
  for (const AssembledPart& p : r.parts)
    if (p.placed_automatically && !p.placement.confident)
      std::fprintf(stderr, "inspire: warning: %s: %s\n", p.name.c_str(), p.placement.message.c_str());
  if (a.json) {
    const nlohmann::json out = {{"query", a.mesh}, {"library", a.library}, {"out", a.out}, {"format", e.format},
                                {"nodes", e.nodes}, {"faces", e.faces}, {"all_confident", r.all_confident},
                                {"parts", list}, {"seconds", r.seconds}};
    std::cout << json_text(out, 2) << "\n";
  } else {
    print_summary(list, a, e, r.seconds);
  }
  return 0;
}

}  // namespace

void register_assemble_commands(CLI::App& app, Action& action) {
  auto sa = std::make_shared<AssembleArgs>();
  CLI::App* s = app.add_subcommand("assemble", "Place suggestions on a mesh and export the composite");
  s->add_option("mesh", sa->mesh, "Query mesh file")->required();
  s->add_option("--library,-l", sa->library, "Library file the suggestion ids come from")->required();
  s->add_option("--add,-a", sa->add, "Suggestion id <model id>.<segment> to add (repeatable)")->required();
  s->add_option("--transform,-t", sa->transforms,
                "4x4 similarity (16 numbers, row-major, quoted) from the suggestion's model to the query, one per "
                "--add in order, or 'auto' (default: automatic placement)");
  s->add_flag("--glue", sa->glue, "Glue each part to the query surface");
  s->add_flag("--remesh", sa->remesh, "Remesh each part to the query's mean edge length");
  s->add_flag("--mirror", sa->mirror, "Add the mirrored copy of parts off the query's symmetry plane");
  s->add_option("--out,-o", sa->out, "Output file: .glb, .gltf, .obj, .fbx, .ply or .stl")->required();
  s->add_option("--seed", sa->seed, "Seed of the automatic placement");
  s->add_flag("--json", sa->json, "Print the result as JSON");
  s->callback([&action, sa] { action = [sa] { return run_assemble(*sa); }; });
}

}  // namespace inspire
