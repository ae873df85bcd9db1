// Part suggestions (paper sections 3 and 4.1; BRIEF.md online steps 2-5): retrieve library
// models of similar gross structure, diversify them, score every sample of each retrieved
// model by its best correspondence to the query, and offer the segments whose mean score is
// low (parts the query lacks). Duplicates of earlier suggestions are dropped by comparing
// segment signatures; the walk goes down the diversified list until `models` models have
// given suggestions.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "descriptors/histogram_pyramid.h"
#include "library/analyze.h"
#include "search/correspondence.h"
#include "suggest/consensus.h"
#include "suggest/local_removal.h"
#include "suggest/query_scale.h"
#include "suggest/suggestion_library.h"

namespace inspire {

struct SuggestOptions {
  int models = 12;              // library models that must give suggestions (paper: 12)
  int max_models_scanned = 60;  // give up after this many retrieved models
  // MMR diversity of the retrieval list. Paper: 0.3. Measured on LPSB part completion (304
  // models, 100 tests, ranking kRoundRobin, pool 24): lambda 0.7 gives hit@4 / hit@12 /
  // novelty@12 0.54 / 0.65 / 0.67; lambda 0.3 0.46 / 0.60 / 0.71; lambda 1 with one suggestion
  // per model 0.49 / 0.66 / 0.63;
  // the paper's 0.3 over a 60-model pool with the old ranking 0.23 / 0.47 / 0.78.
  // With the current defaults (partial retrieval, skip_repeating_models), 300 tests: 0.7 gives
  // 0.750 / 0.863 / 0.719, 0.6 gives 0.713 / 0.863 / 0.737; 100 tests: 0.8 0.67 / 0.80 / 0.709,
  // 0.7 0.67 / 0.81 / 0.717, 0.6 0.65 / 0.83 / 0.737, 0.5 0.64 / 0.79 / 0.751. 0.6: more
  // diverse pages at about the same hit@12, hit@4 well above its 0.6 target. All 1056 tests:
  // 0.7 0.764 / 0.874 / 0.730, 0.6 0.726 / 0.869 / 0.747.
  float lambda = 0.6f;
  // A segment is a suggestion when its mean correspondence score is below
  // relative_threshold times the mean score of the model's best-matched segment. The paper
  // says only "below a threshold"; scores differ in level from model to model (a model of
  // another class matches everything less well), so the threshold is relative to the part
  // of the model that the query evidently has. On a chair missing its legs, the source
  // chair's legs score 0.80-0.87 of its seat's score, hence 0.9.
  float relative_threshold = 0.9f;
  // A model gives suggestions only when its most novel candidate (the first in the final order)
  // is below this relative score; otherwise it has no clearly missing part and the walk goes on
  // to the next model (not in the paper; 1 or more: off). Its other candidates still only need
  // relative_threshold. Measured on all 1056 LPSB part-completion tests, hit@4 / hit@12 /
  // novelty@12: off 0.724 / 0.861 / 0.777, 0.6 0.729 / 0.864 / 0.781 (run). Replayed from a
  // walk of 20 models: 0.8 0.728 / 0.862 / 0.779; 0.7 0.727 / 0.861 / 0.780; 0.5 0.732 / 0.863
  // / 0.780; 0.45 0.728 / 0.863 / 0.779; each half of the tests alone gains with 0.6. Also
  // rejecting models (with 0.6) for a negative removal gain of their first candidate buys
  // novelty with hits (0.715 / 0.844 / 0.791), as does a small lead of the first candidate over
  // the second (order gap < 0.1: 0.703 / 0.848 / 0.783). Nor does a logistic model over the
  // first candidate's features (relative, order, both removal gains, share, gap to the second,
  // candidates, retrieval similarity and rank) separate the models to reject: trained on half
  // of 300 tests, the 5% of the other half's page models it rates least novel hold 39
  // non-novel first candidates and 36 right ones of 90.
  float model_threshold = 0.6f;
  // Samples whose best query sample is better matched by a sample of another segment (the
  // query's part "belongs" to that segment) count score * (score / owner's score)^claim_power
  // towards their segment's mean: a missing part's samples land on query parts that other
  // segments explain better. 0: plain mean (paper). Measured on LPSB part completion (304
  // models, 100 tests, defaults otherwise): hit@4 / hit@12 / novelty@12 0.55 / 0.66 / 0.665
  // with 0; 0.59 / 0.70 / 0.687 with 4; 0.60 / 0.74 / 0.689 with 8; 0.58 / 0.74 / 0.686 with
  // 16; 0.57 / 0.74 / 0.677 with 64 (nearly hard ownership). Also tried and dropped:
  // subtracting each sample's mean correspondence to 32 query samples (0.53 / 0.67 / 0.654),
  // re-ordering each model's suggestions by their look-alikes among the other models'
  // candidates (no better). Share of same-class models (100 tests, 580) whose first candidate is
  // the cut part, 50.9% with the defaults: segment means of each sample's best SDF-distance-only
  // or spin-only match 38% / 32% alone, at most 51.6% as a factor; the presence of each
  // sample in an entropic semi-relaxed transport of the query onto the model over the 24
  // candidates per sample (query side exact) 47.8% alone, at most 51.7% as a factor. Later
  // (100 tests at the current defaults: 0.66 / 0.81 / 0.776, first candidate the cut part in
  // 64.1% of the same-class models that have it), each sample's score multiplied by the
  // intersection of its and its match's geodesic distance distributions (64 landmarks, 16 bins
  // of distance over the mean geodesic distance, Hilaga et al. 2001): 0.62 / 0.81 / 0.773
  // (62.3%); the same with power 0.5 0.65 / 0.81 / 0.777, 3 0.60 / 0.79 / 0.767; matching by
  // geodesic distribution times SDF-distance histogram instead of the spin image 0.63 / 0.79 /
  // 0.758 (59.9%); the SDF-distance histograms compared by containment (the query's
  // neighbourhood inside the model's, masses from neighbour counts), meant for parts next to
  // the cut, all 1056 tests 0.721 / 0.856 / 0.775 against 0.719 / 0.854 / 0.776. Look-alike
  // segments (segment shapes >= 0.9 alike, shares within a factor 2, e.g. a pair of wings) made
  // one owner for the claim and the coverage: 300 tests 0.693 / 0.860 / 0.768 against 0.703 /
  // 0.860 / 0.768. Two more (300 tests at partial_weight 1, against 0.717 / 0.860 / 0.776):
  // every sample's score divided by how well the first 5 models of the walk match its best
  // query sample's neighbourhood (8 query neighbours, normalized per model; meant for query
  // parts next to the cut, which no model matches well), power 0.5 0.717 / 0.853 / 0.774, 1
  // 0.710 / 0.843 / 0.770, -0.5 0.707 / 0.860 / 0.773, 10 models unsmoothed 0.717 / 0.857 /
  // 0.774; and twins (a symmetric pair, such as an Armadillo's two feet, of which one often
  // looks missing and the other present): each candidate's score the geometric mean of its and
  // its twin's, the twin its most alike segment shape (>= 0.9, shares within a factor 2) 0.713
  // / 0.860 / 0.774, >= 0.95 0.717 / 0.860 / 0.776; the same with the ground truth's twins (same
  // label), replayed: 0.713 / 0.853 / 0.782 at most; at partial_weight 1.45, all 1056 tests,
  // that oracle 0.682 / 0.850 / 0.805 against 0.674 / 0.855 / 0.803. Twins by the model's
  // reflective symmetry (segmentation/symmetry.h; a segment's twin holds the mirror partners,
  // within 0.03, of half its samples), 300 tests at 1.45 (0.667 / 0.840 / 0.793): 0.680 / 0.840
  // / 0.793, with 0.3 of the twin's score 0.663 / 0.840 / 0.791.
  float claim_power = 8.0f;
  // A segment's mean is also multiplied by min(1, owned / expected)^coverage_power, owned being
  // the query samples it owns (see claim_power) and expected its share of the model times the
  // query's samples: a part the query has owns about its share of the query. 0: off.
  // Measured as claim_power (claim_power 8): hit@4 / hit@12 / novelty@12 0.60 / 0.74 / 0.689
  // with 0; 0.61 / 0.77 / 0.700 with 0.5; 0.65 / 0.77 / 0.689 with 1; 0.64 / 0.78 / 0.682
  // with 1.5; 0.61 / 0.74 / 0.670 with 3. Again at later defaults, 300 tests (1: 0.710 / 0.860
  // / 0.777): 0.5 0.697 / 0.840 / 0.777, 1.5 0.710 / 0.870 / 0.776, 2 0.710 / 0.867 / 0.774;
  // all 1056 tests with 1.5: 0.7254 / 0.8703 / 0.7826 against 0.7206 / 0.8646 / 0.7846 (hits
  // for novelty, the target still unmet). claim_power 12 (300 tests): 0.713 / 0.863 / 0.776.
  float coverage_power = 1.0f;
  // Removal cue (not in the paper): the query is "a model minus a part", so a segment whose
  // removal makes its model more like the query is likely the part the query lacks. Among a
  // model's segments below the relative threshold (which stays on the plain means), the order
  // is by mean * exp(-removal_weight * gain), gain = D3 similarity of the query to the model
  // without that segment minus its similarity to the whole model (removal_gains). 0: off.
  // Measured on LPSB part completion (304 models, defaults otherwise), hit@4 / hit@12 /
  // novelty@12: 300 tests 0.690 / 0.823 / 0.679 off, 0.703 / 0.830 / 0.694 with 30; the first
  // 100 of them 0.65 / 0.78 / 0.688 off, 0.63 / 0.76 / 0.700 with 30. The model side is stored
  // at index time or made once per model and kept (SuggestionLibrary::removal): the median query
  // of those 100 takes 0.49 s off, 0.52 s with it (0.57 s when made anew for every query; 2
  // cores). Applying the factor before the threshold as well
  // measured the same (0.703 / 0.837 / 0.693 on the 300) but gave an identical shape
  // suggestions from itself (removing any of its parts lowers the similarity, and the spread of
  // the factors pushed some segments below the threshold).
  float removal_weight = 30.0f;
  // Removal D3s use every removal_stride-th sample (500 of 3000; < 1: off). Stride 3, all 1056
  // LPSB tests: 0.713 / 0.858 / 0.777 against 0.7235 / 0.8655 / 0.7793.
  int removal_stride = 6;
  // The local removal cue (suggest/local_removal.h): the `candidates` lowest-scored segments
  // below the relative threshold also take exp(-weight * gain) into the score that orders them,
  // gain being how much better the model's other samples match the query with local signatures
  // made without the segment. Measured on LPSB part completion (304 models), hit@4 / hit@12 /
  // novelty@12: all 1056 tests off 0.7235 / 0.8655 / 0.7793, on (weight 50, 4 candidates)
  // at stride 8 0.7235 / 0.8646 / 0.7853, stride 6 0.7235 / 0.8646 / 0.7839 (both halves of
  // the tests gaining novelty: even / odd 0.779 -> 0.783, 0.780 -> 0.785), weight 100 at stride
  // 6 0.725 / 0.859 / 0.782; median query 0.46 s off, 0.66 s at stride 8, 0.73 s at stride 6 (2
  // cores). 300 tests: off
  // 0.703 / 0.860 / 0.768; stride 3 0.713 / 0.863 / 0.776 at 1.06 s. First tried on 100 tests
  // with the weight added offline to the order (same-class models whose first candidate is the
  // cut part): 62.7% off, 64.0% with 50, 63.0% with 100, 60.8% with 200; the whole sample set
  // (stride 1) no better than stride 3. Also tried, a spatial test: the share of a segment's
  // samples in empty query space once the model is aligned to the query (Umeyama on the best
  // correspondences, then trimmed ICP): it tells the cut part from the others no better than
  // the scores do (AUC 0.65) and, added, lowers that share (62.7% -> 61.7%). Its probes
  // (LocalRemovalOptions::probe_stride) halve its cost at the same pages within noise. Also
  // tried with the cue: 8 candidates instead of 4 (300 tests 0.710 / 0.850 / 0.777 against
  // 0.710 / 0.860 / 0.778); the parts of the correspondence at the best match (the spin image's
  // and the SDF-distance histogram's means per segment) added to the order: no better (first
  // candidates the cut part 66.4% -> at best 66.6%); a model whose first candidate's local gain
  // is below 0.0025 giving nothing (page entries of same-class models with a lower gain are
  // novel half the time, with a higher one 3 times in 4): 0.590 / 0.687 / 0.803, the right
  // parts of many same-class models lost with the wrong ones; the gain relative to the probes'
  // mean with the segment ((a - b) / b) instead of their difference: weight 10 0.710 / 0.867 /
  // 0.774, 40 0.717 / 0.860 / 0.778, 70 0.723 / 0.863 / 0.770 against 0.710 / 0.860 / 0.777.
  // And a learned order: a softmax over each candidate's order, its order before the
  // consensus, relative mean, plain mean, mean after the claim, coverage ratio, share of its
  // samples matching query samples it owns, both removal gains and share, trained on one half of
  // 300 tests (most novel segment per model), replayed on the other: novelty +0.009 on one
  // half, -0.006 on the other (noise).
  LocalRemovalOptions local_removal;
  float min_segment_share = 0.01f;  // ignore segments smaller than this share of the model
  float max_segment_share = 0.5f;   // ... or larger (the query's body, not a missing part)
  int max_per_model = 4;            // at most this many suggestions from one model
  float duplicate_similarity = 0.9f;  // segment signatures at least this similar are duplicates
  // A model whose most novel candidate duplicates an earlier suggestion gives nothing and does
  // not count towards `models` (not in the paper, which only drops the duplicate and goes on
  // with that model's next candidate). Such a model agrees with the page; its weaker candidates
  // are mostly parts the query has: among same-class models on LPSB whose best candidate was
  // dropped as a duplicate, that candidate was the cut part in 33 of 37 cases. Measured on LPSB
  // part completion (304 models, defaults otherwise), hit@4 / hit@12 / novelty@12: 300 tests
  // 0.750 / 0.863 / 0.697 off, 0.750 / 0.863 / 0.719 on; 100 tests 0.67 / 0.81 / 0.699 off,
  // 0.67 / 0.81 / 0.717 on. Skipping models whose best candidate is merely similar (0.8) to an
  // earlier suggestion: 100 tests 0.66 / 0.78 / 0.737 (hits lost). Demoting such a model's
  // suggestions a round instead of skipping it: no change (0.699). Also tried: skipping models
  // whose most novel candidate has a negative removal gain (the model without it looks less
  // like the query): 300 tests 0.730 / 0.853 / 0.741, novelty bought with hits (also with that
  // rule limited to models with many candidates or a high best mean); dropping candidates
  // whose segment D3 is within 0.8 of a segment of the (segmented) query: 100 tests 0.67 / 0.82
  // / 0.722, no better, and segmenting the query doubles its time.
  bool skip_repeating_models = true;
  std::vector<std::string> more_like;   // suggestion ids: prefer suggestions similar to these
  std::vector<std::string> fewer_like;  // suggestion ids: suppress suggestions similar to these
  float feedback_weight = 1.0f;     // strength of more_like / fewer_like on the ranking
  std::int64_t exclude_model = -1;  // leave this library model out (evaluation)
  // Retrieved models MMR may reorder (0: max_models_scanned); the rest follow by similarity.
  // A small pool keeps the walk among the relevant head of the ranking: with lambda 0.3 and the
  // old ranking, pool 60 -> 24 took hit@12 0.47 -> 0.54 (LPSB, 100 tests). With the current
  // defaults (lambda 0.6, partial retrieval, skip_repeating_models), hit@4 / hit@12 /
  // novelty@12 on 100 tests: pool 16 0.66 / 0.83 / 0.711, 24 0.65 / 0.83 / 0.737, 36 0.65 /
  // 0.82 / 0.759, 48 0.65 / 0.80 / 0.771; 300 tests: 24 0.713 / 0.863 / 0.737, 36 0.713 / 0.860
  // / 0.753; all 1056 tests: 24 0.726 / 0.869 / 0.747, 36 0.720 / 0.865 / 0.763. 36 (three
  // pages of models): more diverse pages at about the same hit@12; 48 starts to cost it.
  int pool = 36;
  // How the page is ordered: 0 novelty x retrieval similarity (the first version); 1 walk
  // order, then novelty within a model; 2 novelty discounted by walk position; 3 round robin:
  // every model's most novel suggestion in walk order, then every model's second, ... (default:
  // hit@4 0.23 -> 0.54 against mode 0 on LPSB, see lambda).
  int rank_mode = 3;
  // Walk the retrieval list in the order of the neighbourhood re-ranking (search/
  // neighbourhood_rerank.h) as `inspire search` does, instead of by raw D3 similarity (paper).
  // Off: it helps whole-model queries (ft 0.62 -> 0.68) but not cut ones, whose neighbourhoods
  // are those of the whole model: LPSB part completion, 100 tests, hit@4 / hit@12 / novelty@12
  // 0.59 / 0.68 / 0.70 raw, 0.57 / 0.68 / 0.70 re-ranked (tests whose class no walked model
  // had: 7 -> 11).
  bool rerank = false;
  // Partial retrieval (not in the paper): every library model gains partial_weight * max(0, its
  // largest removal gain) in similarity before the max_models_scanned best are kept for MMR, so
  // a model that would match the query without one of its parts ranks as such. Uses the
  // removal cue's D3s (SuggestionLibrary::removal: stored by the indexer, so a query only
  // compares, about 4000 compares on the 304 LPSB models). Ignored with rerank. 0: off.
  // Measured on LPSB part completion (304 models, defaults otherwise), hit@4 / hit@12 /
  // novelty@12: 300 tests 0.703 / 0.830 / 0.694 off; 0.747 / 0.853 / 0.691 with 1 lifting only
  // the 60 D3-nearest models (tests whose class no walked model had: 21 -> 17); 0.750 / 0.863
  // / 0.697 with 1 lifting the whole library (retrieval misses 11). The first 100 of them:
  // 0.63 / 0.76 / 0.700 off, 0.68 / 0.79 / 0.696 with the 60 nearest, 0.67 / 0.81 / 0.699 with
  // the whole library. All 1056 tests, 60 nearest -> whole library: 0.755 / 0.860 / 0.707 ->
  // 0.763 / 0.874 / 0.712, retrieval misses 46 -> 27 (Octopus hit@12 0 -> 0.81). Weight, whole
  // library, 300 tests: 0.5: 0.757 / 0.870 / 0.691; 1: 0.750 / 0.863 / 0.697; 2: 0.67 / 0.823 /
  // 0.768 (more models of other classes walked: same-class share of the page 54% -> 43%).
  // The lift itself costs ~2 ms per query; median query 0.54 -> 0.59-0.61 s on the 100 tests
  // (more distinct models walked, so more first reads of local signatures in one run).
  // Again at later defaults (300 tests, 0.710 / 0.860 / 0.777 with 1): 1.25 0.690 / 0.837 /
  // 0.786, 1.5 0.677 / 0.837 / 0.795: novelty at about its price in hits. All 1056 tests at the
  // defaults of 2026-12-22 (1: 0.7235 / 0.8646 / 0.7837): 1.35 0.684 / 0.857 / 0.799, 1.45
  // 0.674 / 0.855 / 0.803, 1.5 0.678 / 0.850 / 0.804 (with coverage_power 1.5 0.679 / 0.851 /
  // 0.800). 1.45 (a deviation from 1, which had been chosen for hits): of the weights tried,
  // the one that meets all three targets of part completion with some margin on each (1.5
  // meets hit@12 by one test, 1.35 misses novelty), novelty bought with hit@4's wide margin and
  // a little of hit@12's. The lift walks more models of other classes (same-class share of the
  // first 12 suggestions 0.423 -> 0.387), whose parts the query lacks 92% of the time, against
  // 62% for same-class models' first candidates; each half of the tests gains novelty (even /
  // odd 0.783 -> 0.804, 0.785 -> 0.801).
  float partial_weight = 1.45f;
  // Cross-model consensus of the segment order (suggest/consensus.h; not in the paper): all
  // 1056 LPSB tests 0.720 / 0.865 / 0.763 off, 0.718 / 0.860 / 0.771 on.
  ConsensusOptions consensus;
  // The query's scale against the library's unit cubes, estimated from its correspondences on
  // the first models of the walk (suggest/query_scale.h; not in the paper; figures there).
  QueryScaleOptions query_scale;
  int threads = 0;                  // retrieved models processed at once (0: TBB's default)
  CorrespondenceIndexOptions correspondence;  // approximate search settings
  LocalSignatureOptions local;      // must match the library's local signatures
};

// How one segment of a retrieved model scored against the query.
struct SegmentScore {
  int segment = 0;
  float score = 0;     // its mean correspondence times the removal factors (low: novel)
  float relative = 0;  // its mean over the model's best-matched segment's mean: below relative_threshold suggests it
  // What orders the model's suggestions (high first): log(the model's highest score / score),
  // blended with its counterparts' in the other models when the consensus takes the model in.
  float order = 0;
  float local_gain = 0;  // its local removal gain (SuggestOptions::local_removal; 0: not tested)
};

// One suggestion: a segment of a library model.
struct Suggestion {
  std::string id;             // "<model id>.<segment>": stable for a given library
  int model_index = 0;        // position in the library index
  std::int64_t model_id = 0;  // library model id
  int segment = 0;            // segment number in that model
  float score = 0;            // SegmentScore::score (low = novel)
  float novelty = 0;          // 1 - SegmentScore::relative, in [0, 1]
  float retrieval_similarity = 0;  // D3 similarity of its model to the query
  float rank_score = 0;       // what the page is sorted by (higher first)
  int rank = 0;               // 1-based position on the page
  int model_rank = 0;         // position of its model in the diversified retrieval list
  float share = 0;            // share of the model's surface
  std::vector<int> faces;     // the model's faces that make up the segment
  Signature signature;        // the segment's D3 signature (duplicate / feedback tests)
};

struct SuggestModelReport {
  int model_index = 0;
  int model_rank = 0;              // position in the diversified retrieval list (1-based)
  int suggestions = 0;             // how many it gave (0 = rejected)
  double ms = 0;                   // time spent on it
  // Every segment of eligible size in the order of SegmentScore::order (most novel first), and `top`,
  // the best-matched segment's mean: why the model gave what it gave (diagnostics).
  std::vector<SegmentScore> segment_scores;
  float top = 0;
  // Id of the earlier suggestion that its most novel candidate duplicates, when it gave nothing
  // for that reason (SuggestOptions::skip_repeating_models); else empty.
  std::string repeats;
  // True when it gave nothing because its most novel candidate was not below
  // SuggestOptions::model_threshold (nothing clearly missing).
  bool unclear = false;
};

struct SuggestResult {
  std::vector<Suggestion> suggestions;     // ranked page
  std::vector<SuggestModelReport> models;  // every model looked at, in order
  std::string reason;                      // why there are none, when there are none
  float query_scale = 1;                   // the scale the query was matched at (SuggestOptions::query_scale)
  double seconds = 0;                      // wall time
};

// Called as soon as each model is done, with that model's new suggestions (possibly none). The
// first consensus.models models of the walk are done together (each one's order depends on the
// others'), the rest one by one.
using SuggestionStream = std::function<void(const SuggestModelReport&, const std::vector<Suggestion>&)>;

// Query side of the pipeline: samples with SDF and global signatures (analyze_mesh), plus
// the local signatures.
struct SuggestQuery {
  ShapeAnalysis analysis;
  LocalSignatures local;
};
SuggestQuery prepare_query(ShapeAnalysis analysis, const SuggestOptions& options = {});

// Suggestions for `query`. Unknown ids in more_like / fewer_like throw InputError naming the id.
SuggestResult suggest(const SuggestQuery& query, const SuggestionLibrary& library, const SuggestOptions& options = {},
                      const SuggestionStream& stream = {});

// Parses "<model id>.<segment>"; throws InputError for a malformed id or one this library
// does not have.
std::pair<int, int> parse_suggestion_id(const std::string& id, const SuggestionLibrary& library);

// Removal gains (SuggestOptions::removal_weight): for every segment of `model`, the D3
// similarity of `query` to the model's samples without that segment minus the similarity of
// `query` to all of them. Both shapes' D3 (default D3Options) are computed on every
// options.removal_stride-th sample, with the SDF values as sampled on the whole shapes.
// Segments outside [min_segment_share, max_segment_share] and shapes without SDF values get 0.
// `query_d3`, when not empty, is the query's D3 on those samples (removal_d3 of the query),
// computed once per query. The model side is library/removal_d3.h's removal_signatures.
std::vector<float> removal_gains(const SampleSet& query, const SuggestionModel& model, const SuggestOptions& options = {},
                                 const Signature& query_d3 = {});
// The removal signatures' settings that `options` implies (removal_stride and the eligible
// segment shares): what removal_gains and SuggestionLibrary::removal are asked for.
RemovalOptions removal_options(const SuggestOptions& options);

}  // namespace inspire
