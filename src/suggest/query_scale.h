// Scale of a query against the library's unit cubes, estimated from its correspondences.
//
// Every shape is normalized to the unit cube by its bounding box (geometry/normalize.h). A query
// missing a part that spanned its longest side (a chair without its legs, a hand without its
// fingers) gets a smaller box than the whole shape would, so its remaining parts come out larger
// than their counterparts in the library's (whole) models; the local signatures measure
// distances in unit-cube units (descriptors/local_signature.h), and the SDF is divided by the
// query's own diameter, which shrank with its box. On the LPSB part-completion tests a quarter
// of the cut queries lose more than 5% of their box's longest side, a tenth more than 20%.
//
// The estimate: the query's best-matched samples on the first retrieved models are mostly on
// parts the query and the model share, so distances between pairs of such matched samples, on
// the model over on the query, give the scale the query's unit cube is off by. The median over
// a fixed subsample of pairs per model, then the median over the models. It stops short of the
// full correction, and on real data it is weak (docs/experiments/suggestion.md, "query_scale").
// Our addition, not in Chaudhuri & Koltun 2010.
#pragma once

#include <vector>

#include "core/mesh.h"
#include "search/correspondence.h"

namespace inspire {

struct QueryScaleOptions {
  // First usable models of the walk whose correspondences vote (0: off).
  int models = 5;
  float confident = 0.3f;      // share of each model's samples, best matched first, that vote
  float min_distance = 0.1f;   // sample pairs closer than this on the query (unit cube) do not vote
  float trigger = 0.97f;       // the query is rescaled only when the estimate is below this
  float min_scale = 0.5f;      // the estimate is clamped to [min_scale, 1] (a cut only shrinks a box)
  bool scale_sdf = true;       // the SDF is multiplied by the scale too (its diameter shrank likewise)
};

// query_P: the query's samples (N by 3, unit cube). models[k]: the samples of a library model
// (M_k by 3, unit cube) and matches[k] its correspondence against the query (M_k scores and
// best query samples). Returns the scale in [min_scale, 1]; 1 when nothing votes.
float estimate_query_scale(const MatX3f& query_P, const std::vector<const MatX3f*>& models,
                           const std::vector<CorrespondenceResult>& matches, const QueryScaleOptions& options = {});

// The query's samples scaled by `scale` about their centroid (and their SDF, with scale_sdf).
SampleSet rescale_samples(const SampleSet& samples, float scale, bool scale_sdf);

}  // namespace inspire
