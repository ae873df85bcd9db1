// inspire generate-library / inspire demo
#include <CLI/CLI.hpp>

#include <cstdio>
#include <memory>

#include "cli/subcommands.h"
#include "core/error.h"
#include "core/progress.h"
#include "library/indexer.h"
#include "library/library_index.h"
#include "synth/generator.h"

namespace inspire {
namespace fs = std::filesystem;

namespace {

struct GenArgs {
  std::string out;
  int per_class = 18;
  unsigned long long seed = 2010;
};

int run_generate(const GenArgs& a) {
  GenerateLibraryOptions o;
  o.models_per_class = a.per_class;
  o.seed = a.seed;
  const auto r = generate_library(a.out, o);
  std::printf("wrote %zu models in %d classes (%lld faces) to %s in %.1f s\n", r.models.size(), r.num_classes,
              r.total_faces, a.out.c_str(), r.seconds);
  return 0;
}

struct DemoArgs {
  std::string workdir = "build/demo";
};

int run_demo(const DemoArgs& a) {
  const fs::path dir = a.workdir, data = dir / "library", lib = dir / "default.inspire";
  if (!fs::exists(data / ".complete")) {
    std::printf("demo: generating the embedded default library in %s\n", data.c_str());
    const auto r = generate_library(data, GenerateLibraryOptions{});
    std::FILE* f = std::fopen((data / ".complete").c_str(), "w");
    if (f) std::fclose(f);
    std::printf("demo: %zu models in %d classes\n", r.models.size(), r.num_classes);
  }
  const auto files = collect_mesh_files({data});
  {
    ProgressBar bar("demo: indexing", files.size());
    const IndexResult r = index_library({data}, lib, IndexOptions{}, bar.callback());
    bar.finish();
    std::printf("demo: library %s: %d added, %d unchanged, %d failed\n", lib.c_str(), r.added + r.updated,
                r.unchanged, r.failed);
  }
  // Query: one of the generated shapes with a part removed (an airplane without its wings).
  std::vector<std::string> labels;
  Mesh full = generate_model("Airplane", 3, 77, &labels);
  Mesh query;
  std::vector<Eigen::Vector3i> faces;
  for (int f = 0; f < full.num_faces(); ++f)
    if (labels[static_cast<std::size_t>(f)] != "wing") faces.push_back(full.F.row(f));
  query.V = full.V;
  query.F.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (std::size_t i = 0; i < faces.size(); ++i) query.F.row(static_cast<Eigen::Index>(i)) = faces[i];
  query.face_node.assign(faces.size(), 0);
  query.nodes = {"query"};
  std::printf("demo: query = a generated airplane with its wings removed (%d of %d faces)\n", query.num_faces(),
              full.num_faces());
  LibraryStore store = LibraryStore::open(lib, OpenMode::kReadOnly);
  const LibraryIndex index = LibraryIndex::load(store);
  const ShapeAnalysis q = analyze_mesh(query);
  const SearchResult sr = index.search(q.d3, q.d2, SearchOptions{}, q.panorama);
  std::printf("%-5s %-9s %-10s %-10s %s\n", "rank", "relevance", "similarity", "class", "path");
  for (std::size_t k = 0; k < sr.hits.size(); ++k) {
    const auto& h = sr.hits[k];
    const ModelRecord& m = index.models()[static_cast<std::size_t>(h.index)];
    std::printf("%-5zu %-9d %-10.4f %-10s %s\n", k + 1, h.relevance_rank, h.similarity, m.class_name.c_str(),
                m.path.c_str());
  }
  std::printf("demo: ranked by D3 similarity, diversified by MMR (lambda 0.3). Try: build/inspire search <mesh> --library %s\n",
              lib.c_str());
  return 0;
}

}  // namespace

void register_demo_commands(CLI::App& app, Action& action) {
  auto ga = std::make_shared<GenArgs>();
  CLI::App* gen = app.add_subcommand("generate-library", "Write the embedded default library (part-labeled models)");
  gen->add_option("--out,-o", ga->out, "Output folder")->required();
  gen->add_option("--per-class", ga->per_class, "Models per class")->check(CLI::Range(1, 1000));
  gen->add_option("--seed", ga->seed, "Generator seed");
  gen->callback([&action, ga] { action = [ga] { return run_generate(*ga); }; });

  auto da = std::make_shared<DemoArgs>();
  CLI::App* demo = app.add_subcommand("demo", "Build the default library and run a search on it");
  demo->add_option("--workdir", da->workdir, "Where the default library is generated and indexed");
  demo->callback([&action, da] { action = [da] { return run_demo(*da); }; });
}

}  // namespace inspire
