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
// full correction: a synthetic chair whose box lost 43% gets 0.73 (tests/suggest/suggest_test.cpp).
// Matching again at 0.73 and estimating again gives about 1 (above the trigger), so the
// shortfall is the estimator's own, not the matches' being made at the wrong scale. On real
// data it is weak: over the 1056 LPSB tests the rescaled queries' estimates hardly follow the
// true box ratio (log-log slope 0.05), half the tests whose box lost over 40% are not rescaled,
// and 148 of the 728 whose box did not shrink are (median estimate 0.94). Its gain is the cut
// queries it catches (109: hit@12 92 -> 97) less its false alarms (161: 129 -> 127); a lower
// trigger does not help (replayed: 0.95 0.717 / 0.851 / 0.776, 0.90 0.717 / 0.852 / 0.776). Our
// addition, not in Chaudhuri & Koltun 2010.
#pragma once

#include <vector>

#include "core/mesh.h"
#include "search/correspondence.h"

namespace inspire {

struct QueryScaleOptions {
  // First usable models of the walk whose correspondences vote (0: off). All 1056 LPSB tests,
  // hit@4 / hit@12 / novelty@12: 0.713 / 0.851 / 0.775 off, 0.719 / 0.854 / 0.776 with 5 (a
  // quarter of the queries rescaled; 3 models with the SDF left alone 0.714 / 0.853 / 0.775).
  // A rescaled query makes its local signatures again (~50 ms), places them in the first
  // correspondence index's subspaces (~30-60 ms; CorrespondenceIndex's borrowing constructor)
  // and matches the voting models again; with an index fitted anew, 0.25-0.4 s more per page.
  // Ant/81 in the server (2 cores, rescaled): the same page again 0.46-0.53 s off, 0.61-0.66 s
  // on; a fresh server's first page 0.84-0.88 s off, 1.04-1.08 s on.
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
