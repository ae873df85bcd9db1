// inspire suggest
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>
#include <map>
#include <memory>

#include "cli/subcommands.h"
#include "core/error.h"
#include "core/printable.h"
#include "geometry/normalize.h"
#include "io/export_mesh.h"
#include "io/load_mesh.h"
#include "render/offscreen_renderer.h"
#include "render/palette.h"
#include "render/png_writer.h"
#include "suggest/suggest.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

struct SuggestArgs {
  std::string mesh, library, out;
  std::vector<std::string> more_like, fewer_like;
  int models = 12;
  float lambda = SuggestOptions{}.lambda;  // MMR diversity of the retrieval walk
  bool json = false;
  bool no_sheet = false;
};

int run_suggest(const SuggestArgs& a) {
  LibraryStore store = LibraryStore::open(a.library, OpenMode::kReadOnly);
  const SuggestionLibrary lib = SuggestionLibrary::load(store);
  if (lib.size() == 0)
    throw InputError(a.library + ": no model has segments and local signatures yet; run `inspire index` on it again");
  if (!lib.index().graph_note().empty()) std::fprintf(stderr, "note: %s\n", lib.index().graph_note().c_str());
  if (lib.without_removal() > 0)
    std::fprintf(stderr, "note: %d models of %s lack stored removal signatures (an older library); they are made now, "
                 "which is slower. `inspire index` on the library adds them.\n", lib.without_removal(), a.library.c_str());
  AnalyzeOptions ao;
  if (auto n = store.meta_get("samples")) ao.sampling.count = std::stoi(*n);
  const Mesh query_mesh = load_mesh(a.mesh).mesh;
  SuggestOptions so;
  so.models = a.models;
  so.lambda = a.lambda;
  so.more_like = a.more_like;
  so.fewer_like = a.fewer_like;
  const SuggestQuery q = prepare_query(analyze_mesh(query_mesh, ao), so);
  const SuggestResult r = suggest(q, lib, so, [&](const SuggestModelReport& m, const std::vector<Suggestion>& s) {
    if (a.json) return;
    const ModelRecord& rec = lib.index().models()[static_cast<std::size_t>(m.model_index)];
    const std::string why = !m.repeats.empty() ? ", its best repeats " + m.repeats : m.unclear ? ", nothing clearly missing" : "";
    std::fprintf(stderr, "  model %2d %-10s %-40s %d suggestion%s%s (%.0f ms)\n", m.model_rank, rec.class_name.c_str(),
                 fs::path(rec.path).filename().c_str(), m.suggestions, s.size() == 1 ? "" : "s", why.c_str(), m.ms);
  });
  warn_damaged(lib.damaged());  // those found at load and those the query found

  nlohmann::json list = nlohmann::json::array();
  std::map<int, Mesh> sources;  // library model index -> its mesh in original units
  auto source = [&](int mi) -> const Mesh& {
    auto it = sources.find(mi);
    if (it != sources.end()) return it->second;
    const ModelRecord& rec = lib.index().models()[static_cast<std::size_t>(mi)];
    Mesh m = load_mesh(rec.path).mesh;
    if (m.num_faces() != rec.faces)
      throw InputError(rec.path + ": the file changed since it was indexed; run `inspire index` again");
    return sources.emplace(mi, std::move(m)).first->second;
  };
  if (!a.out.empty()) fs::create_directories(a.out);
  for (const Suggestion& s : r.suggestions) {
    const ModelRecord& rec = lib.index().models()[static_cast<std::size_t>(s.model_index)];
    nlohmann::json j = {{"id", s.id},         {"model", rec.path},       {"model_id", rec.id},
                        {"class", rec.class_name}, {"segment", s.segment}, {"score", s.score},
                        {"novelty", s.novelty}, {"rank", s.rank},        {"rank_score", s.rank_score},
                        {"model_rank", s.model_rank}, {"faces", s.faces.size()}, {"share", s.share}};
    if (!a.out.empty()) {
      const Mesh part = extract_faces(source(s.model_index), s.faces);
      const Vec3 lo = part.V.colwise().minCoeff(), hi = part.V.colwise().maxCoeff();
      j["bbox"] = {{lo.x(), lo.y(), lo.z()}, {hi.x(), hi.y(), hi.z()}};
      const std::string stem = "suggestion_" + std::to_string(s.rank) + "_" + s.id;
      for (const char* ext : {".glb", ".obj"}) export_meshes({{"suggestion_" + s.id, &part, kHighlightColor}}, fs::path(a.out) / (stem + ext));
      j["file"] = stem + ".glb";
      j["file_obj"] = stem + ".obj";
    }
    list.push_back(j);
  }
  nlohmann::json manifest = {{"query", a.mesh}, {"library", a.library}, {"suggestions", list},
                             {"models_examined", r.models.size()}, {"seconds", r.seconds},
                             {"query_scale", r.query_scale}};
  if (!r.reason.empty()) manifest["reason"] = r.reason;

  if (!a.out.empty() && !a.no_sheet) {
    // Contact sheet: the query, then each suggestion in red on its faint source model.
    RenderOptions ro;
    ro.width = ro.height = 256;
    ro.views = {default_views().front()};
    OffscreenRenderer renderer;
    std::vector<Image> tiles;
    std::vector<std::string> captions;
    RenderItem qi;
    qi.mesh = &query_mesh;
    qi.color = Vec3(0.2f, 0.75f, 0.3f);  // the paper's green query
    tiles.push_back(renderer.render({qi}, ro));
    captions.push_back("query");
    for (const Suggestion& s : r.suggestions) {
      const Mesh& src = source(s.model_index);
      RenderItem ctx, part;
      ctx.mesh = &src;
      ctx.alpha = 0.15f;
      part.mesh = &src;
      part.faces = s.faces;
      part.color = kHighlightColor;
      tiles.push_back(renderer.render({part, ctx}, ro));
      captions.push_back("#" + std::to_string(s.rank) + " " + s.id);
    }
    TileOptions to;
    to.columns = 5;
    to.padding = 4;
    to.labels = captions;
    write_png(tile_images(tiles, to), fs::path(a.out) / "contact_sheet.png");
    manifest["contact_sheet"] = "contact_sheet.png";
  }
  if (!a.out.empty()) {
    std::FILE* f = std::fopen((fs::path(a.out) / "suggestions.json").c_str(), "w");
    if (!f) throw InputError(a.out + ": cannot write suggestions.json");
    const std::string text = json_text(manifest, 2) + "\n";
    std::fwrite(text.data(), 1, text.size(), f);
    std::fclose(f);
  }
  if (a.json) {
    std::cout << json_text(manifest, 2) << "\n";
  } else if (r.suggestions.empty()) {
    std::printf("no suggestions: %s\n", r.reason.c_str());
  } else {
    std::printf("%-5s %-10s %-8s %-7s %-10s %s\n", "rank", "id", "score", "faces", "class", "model");
    for (const auto& j : list)
      std::printf("%-5d %-10s %-8.3f %-7zu %-10s %s\n", j["rank"].get<int>(), j["id"].get<std::string>().c_str(),
                  j["score"].get<double>(), j["faces"].get<std::size_t>(), j["class"].get<std::string>().c_str(),
                  j["model"].get<std::string>().c_str());
    char scale[96] = "";
    if (r.query_scale < 1)  // SuggestOptions::query_scale
      std::snprintf(scale, sizeof scale, "; query matched at %.2f of its size (its parts looked large for the library)", r.query_scale);
    std::printf("(%zu suggestions from %zu models examined in %.2f s%s%s)\n", r.suggestions.size(), r.models.size(),
                r.seconds, scale, a.out.empty() ? "" : ("; files in " + a.out).c_str());
  }
  return 0;
}

}  // namespace

void register_suggest_commands(CLI::App& app, Action& action) {
  auto sa = std::make_shared<SuggestArgs>();
  CLI::App* s = app.add_subcommand("suggest", "Suggest parts that a shape lacks, from similar library models");
  s->add_option("mesh", sa->mesh, "Query mesh file")->required();
  s->add_option("--library,-l", sa->library, "Library file")->required();
  s->add_option("--out,-o", sa->out, "Folder for suggestion meshes (GLB, OBJ), suggestions.json and contact_sheet.png");
  s->add_option("--more-like", sa->more_like, "Suggestion id: prefer suggestions like it (repeatable)");
  s->add_option("--fewer-like", sa->fewer_like, "Suggestion id: suppress suggestions like it (repeatable)");
  s->add_option("--models", sa->models, "Library models that must give suggestions (paper: 12)")->check(CLI::Range(1, 1000));
  s->add_option("--lambda", sa->lambda,
                 "Diversity of the models suggestions come from: 1 = by relevance only, lower = more varied "
                 "(MMR among models close to the best; default " + std::to_string(SuggestOptions{}.lambda).substr(0, 3) + ")")
      ->check(CLI::Range(0.0, 1.0));
  s->add_flag("--no-contact-sheet", sa->no_sheet, "Skip the contact sheet PNG");
  s->add_flag("--json", sa->json, "Print the manifest as JSON");
  s->footer(
      "Columns: rank = place on the page (each model's most novel part in retrieval order, then each model's second, "
      "...; more / fewer like this move parts up or down); id = <model id>.<segment>; score = how much of this part "
      "the shape already has: the mean correspondence score of the segment's samples with the query, times its "
      "removal factors (low = clearly missing; not a probability, compare within one query); faces = the part's "
      "faces. JSON also has novelty = 1 - the segment's mean correspondence over that of its model's best-matched "
      "segment (0..1, high = novel), share = the part's share of its source model's surface (the percentage on the "
      "web UI's and the Blender panel's cards) and model_rank = its model's place in the retrieval list (\"model N\" "
      "on the cards).");
  s->callback([&action, sa] { action = [sa] { return run_suggest(*sa); }; });
}

}  // namespace inspire
