// `inspire eval segmentation`: segmentation quality on a labeled library (BRIEF.md "How we
// measure quality"): the Princeton Segmentation Benchmark's Rand Index error (Chen, Golovinskiy
// and Funkhouser 2009) of our face segmentation against every human segmentation of a model
// (<id>_seg/*.seg), averaged per model, then over models; and the same against the model's part
// labels (<id>_labels.txt) split into connected pieces, with the part-level overlap of
// eval/part_overlap.h against those pieces.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/progress.h"
#include "library/analyze.h"

namespace inspire {

struct SegmentationEvalOptions {
  AnalyzeOptions analyze;  // sampling, SDF and segmentation options (as indexing uses them)
  int max_queries = 0;     // > 0: evaluate only this many models, spread evenly (reproducible)
  int threads = 0;         // models segmented in parallel (0 = all cores); each model runs on one
};

// One model's figures.
struct SegmentationModelScore {
  std::string path;
  std::string class_name;          // the model's parent folder
  int faces = 0;
  int segments = 0;                // our segment count
  int human_segmentations = 0;     // <id>_seg/*.seg files read
  double human_segments = 0;       // mean segment count of those
  double rand_index_error = 0;     // mean 1 - RI against the human segmentations (-1: none)
  double rand_index_error_labels = 0;  // 1 - RI against the labels split into pieces (-1: none)
  double part_iou_labels = -1;     // eval/part_overlap.h against the label pieces: mean best IoU (-1: none)
  double part_recall_labels = -1;  // ... share of label pieces matched by one segment at IoU >= 0.5
  double part_merged_labels = -1;  // ... share missed inside a larger segment (too few segments)
  double part_split_labels = -1;   // ... share missed split over segments (too many)
  int shells = 0;                  // shells of >= 1% of the area (with two shells or more; else 0)
  int split_shells = 0;            // ... whose largest segment holds < 90% of the shell
  bool shell_parts = false;        // the segments follow the shells (segmentation/shell_parts.h)
  double rand_index_error_nodes = -1;  // 1 - RI against the scene-graph nodes (-1: fewer than 2 nodes)
  double seconds = 0;              // segment_mesh alone: CPU seconds of the one thread it ran on
  double wall_seconds = 0;         // the same in wall time (inflated when the machine is busy)
  double analysis_seconds = 0;     // loading, normalization, sampling and SDF, one core (wall)
};

struct SegmentationEvalResult {
  double rand_index_error = 0;         // mean over models with human segmentations
  double rand_index_error_labels = 0;  // mean over models with a labels file
  double part_iou_labels = 0;          // mean over models with label pieces of >= 1% of the area
  double part_recall_labels = 0;       // (eval/part_overlap.h): best IoU, share matched at 0.5,
  double part_merged_labels = 0;       //   shares missed inside a larger segment
  double part_split_labels = 0;        //   and split over several
  double segments_per_model = 0;       // our mean segment count
  double human_segments_per_model = 0; // mean segment count of the human segmentations
  double seconds_per_model = 0;        // segment_mesh alone, one core (thread CPU time), mean
  double max_seconds = 0;              // the slowest model's segment_mesh (thread CPU time)
  double wall_seconds_per_model = 0;   // segment_mesh alone, wall time, mean
  double analysis_seconds_per_model = 0;  // loading, sampling + SDF before it, one core (wall), mean
  double split_shell_share = 0;        // over the shells of >= 1% of multi-shell models: share split between segments
  int multi_shell_models = 0;          // models with two shells or more
  int shell_part_models = 0;           // models segmented along their shells
  double rand_index_error_nodes = -1;  // mean 1 - RI against the nodes, over models with >= 2 nodes (-1: none)
  int multi_node_models = 0;
  int count = 0;                       // models measured
  int failed = 0;                      // models that could not be read or segmented
  nlohmann::json per_class;            // {"Class": {"rand_index_error", "rand_index_error_labels", "part_iou_labels",
                                       //  "part_recall_labels", "part_merged_labels", "part_split_labels", "segments", "count"}}
  std::vector<SegmentationModelScore> models;
  std::vector<std::string> errors;     // "path: message" of each failed model
};

// Every mesh under `library_dir` with a <id>_seg folder or <id>_labels.txt beside it (every mesh
// when none has, for the shell and node figures alone) is
// loaded, normalized, sampled, given SDF and segmented exactly as indexing does it
// (AnalyzeOptions), and compared with its references. Throws InputError for a missing folder or
// one without such meshes. A model whose files disagree (a .seg of another face count) counts
// as failed. `progress` is called with (done, total) models.
SegmentationEvalResult evaluate_segmentation(const std::filesystem::path& library_dir, const SegmentationEvalOptions& options,
                                             const ProgressFn& progress = {});

// The human segmentations of a mesh: every <stem>_seg/*.seg beside it (one 0-based segment
// number per line, in face order), sorted by file name. Throws InputError for a file with
// another count than `faces` or a non-integer line. Missing folder: empty.
std::vector<std::vector<int>> read_human_segmentations(const std::filesystem::path& mesh, int faces);

// Part labels split into connected pieces: faces sharing an edge (vertices welded by position)
// and a label are in one piece. Returns one piece id per face.
std::vector<int> label_pieces(const Mesh& mesh, const std::vector<int>& face_label);

// The figures as `inspire eval segmentation --json` prints them; with per_model, also a
// "models" array of every model's figures.
nlohmann::json to_json(const SegmentationEvalResult& r, bool per_model = false);

}  // namespace inspire
