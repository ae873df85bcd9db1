// The per-shape pipeline shared by indexing (library models) and querying: load, normalize
// to the unit cube, sample, shape diameter, global signatures (BRIEF.md steps 1-7) and the
// panorama views (descriptors/panorama.h; one Embree scene serves the SDF and the views).
#pragma once

#include <filesystem>
#include <string>

#include "core/mesh.h"
#include "descriptors/d2.h"
#include "descriptors/d3.h"
#include "descriptors/histogram_pyramid.h"
#include "descriptors/local_recipe.h"
#include "descriptors/local_signature.h"
#include "descriptors/panorama.h"
#include "descriptors/shape_diameter.h"
#include "library/removal_d3.h"
#include "library/segment_labels.h"
#include "sampling/sample_surface.h"
#include "segmentation/segment_mesh.h"

namespace inspire {

struct AnalyzeOptions {
  SampleSurfaceOptions sampling;  // N samples (paper: 3000), seed
  ShapeDiameterOptions sdf;       // cone of rays (paper: 120 degrees, 30 rays)
  D3Options d3;                   // D3 histogram (paper section 2). Defaults deviate from the
                                  // paper (d3_paper_options(): one SDF channel, 32^3, unit-cube
                                  // distances): three 16^3 channels, kMaxPairwise distances;
                                  // measured better: docs/experiments/library.md#d3-defaults
  D2Options d2;                   // D2 baseline (Osada et al. 2002)
  PanoramaOptions panorama;       // panoramic views (Papadakis et al. 2010; not in the
                                  // fingerprint: the blob records its own options)
  QuantizeOptions quantize;       // storage of the signatures
  bool parallel = true;           // TBB inside one shape (off when the caller runs shapes in parallel)
  bool library_stages = false;    // also segment (paper 3.1) and compute local signatures (3.2):
                                  // what a library model needs to give suggestions
  SegmentationOptions segmentation;   // with library_stages
  LocalSignatureOptions local;        // with library_stages
  RemovalOptions removal;             // with library_stages: removal signatures (not in the
                                      // fingerprint: the blob records its own options)
};

// Everything computed for one shape. A value type.
struct ShapeAnalysis {
  Mesh mesh;            // the shape in unit-cube coordinates
  Similarity to_unit;   // original coordinates -> unit cube
  SampleSet samples;    // N samples with normals, faces and normalized SDF
  Signature d3;         // quantized D3 pyramid
  Signature d2;         // quantized D2 pyramid
  Panorama panorama;    // panoramic view features
  LocalSignatures local;    // with library_stages: one local signature per sample
  LocalRecipe local_recipe; // with library_stages: what makes `local` again from `samples` (stored)
  SegmentLabels segments;   // with library_stages: segment of every face and sample
  RemovalSignatures removal;  // with library_stages: D3 without each segment (library/removal_d3.h)
  double seconds = 0;   // wall time of analyze_mesh (analyze_file: with loading)
  double cpu_seconds = 0;  // CPU time of the calling thread for the same work (the true cost
                           // per model when shapes run one per thread, options.parallel off)
};

// The library stages alone (segmentation, local signatures, removal signatures) on a mesh in
// unit-cube coordinates whose samples already have SDF; fills a.local, a.local_recipe,
// a.segments, a.removal.
void run_library_stages(ShapeAnalysis& a, const AnalyzeOptions& options);

// Runs the pipeline on `mesh` (original coordinates). Throws InputError when the mesh has
// no area to sample.
ShapeAnalysis analyze_mesh(Mesh mesh, const AnalyzeOptions& options = {});

// load_mesh + analyze_mesh. Throws InputError naming the file.
ShapeAnalysis analyze_file(const std::filesystem::path& path, const AnalyzeOptions& options = {});

// A short string that changes whenever an option that affects stored results changes; kept
// in the library's meta table so a library built with other settings is re-indexed.
std::string analysis_fingerprint(const AnalyzeOptions& options);

// The same for the segmentation alone ("v1": the SDF segmentation without shell parts, what
// libraries made before segmentation/shell_parts.h hold); a library whose segmentation differs
// gets its library stages made again from its stored samples, its signatures kept.
std::string segmentation_fingerprint(const SegmentationOptions& options);

}  // namespace inspire
