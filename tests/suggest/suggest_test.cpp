// Suggestion engine on small libraries built in code from the generator's part-labeled
// models: a shape missing a part gets it back, an identical shape gets nothing from itself,
// feedback moves the ranking, and bad ids are refused.
#include "suggest/suggest.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <set>

#include "core/error.h"
#include "geometry/normalize.h"
#include "synth/generator.h"

using namespace inspire;

namespace {

struct Built {
  std::vector<Mesh> meshes;
  std::vector<std::vector<std::string>> labels;
  std::unique_ptr<SuggestionLibrary> library;
};

// `count` models of each class, analyzed with segmentation and local signatures.
Built build_library(const std::vector<std::string>& classes, int count) {
  Built b;
  std::vector<ModelRecord> records;
  std::vector<Signature> d3, d2;
  std::vector<SuggestionModel> models;
  AnalyzeOptions ao;
  ao.library_stages = true;
  ao.sampling.count = 2000;
  for (const auto& cls : classes)
    for (int k = 0; k < count; ++k) {
      std::vector<std::string> labels;
      Mesh m = generate_model(cls, k, 2010, &labels);
      ShapeAnalysis a = analyze_mesh(m, ao);
      ModelRecord rec;
      rec.id = static_cast<std::int64_t>(records.size()) + 1;
      rec.class_name = cls;
      rec.path = cls + std::to_string(k);
      rec.faces = m.num_faces();
      records.push_back(rec);
      d3.push_back(a.d3);
      d2.push_back(a.d2);
      SuggestionModel sm;
      sm.samples = a.samples;
      sm.local = a.local;
      sm.face_segment = a.segments.face_segment;
      sm.sample_segment = a.segments.sample_segment;
      // The analysis's removal signatures, except for the first model (made on first use).
      if (records.size() > 1) sm.removal = std::make_shared<const RemovalSignatures>(a.removal);
      finish_segment_stats(sm);
      models.push_back(std::move(sm));
      b.meshes.push_back(std::move(m));
      b.labels.push_back(std::move(labels));
    }
  b.library = std::make_unique<SuggestionLibrary>(LibraryIndex::from_signatures(records, d3, d2), std::move(models));
  return b;
}

Mesh without_label(const Mesh& m, const std::vector<std::string>& labels, const std::string& drop) {
  Mesh q;
  q.V = m.V;
  std::vector<Eigen::Vector3i> f;
  for (int i = 0; i < m.num_faces(); ++i)
    if (labels[static_cast<std::size_t>(i)] != drop) f.push_back(m.F.row(i));
  q.F.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (std::size_t i = 0; i < f.size(); ++i) q.F.row(static_cast<Eigen::Index>(i)) = f[i];
  q.face_node.assign(f.size(), 0);
  q.nodes = {"q"};
  return q;
}

// Share of a suggestion's faces that carry `label` in its model.
double label_share(const std::vector<std::vector<std::string>>& labels, const Suggestion& s, const std::string& label) {
  int n = 0;
  for (int f : s.faces) n += labels[static_cast<std::size_t>(s.model_index)][static_cast<std::size_t>(f)] == label;
  return s.faces.empty() ? 0 : static_cast<double>(n) / static_cast<double>(s.faces.size());
}

const Built& library() {
  static Built b = build_library({"Airplane", "Chair"}, 3);
  return b;
}

SuggestResult suggest_for(const Mesh& q, SuggestOptions o = {}) {
  AnalyzeOptions ao;
  ao.sampling.count = 2000;
  return suggest(prepare_query(analyze_mesh(q, ao), o), *library().library, o);
}

}  // namespace

TEST(Suggest, ShapeMissingAPartGetsItBackFromItsSourceModel) {
  // Three airplanes and one chair; the chair without its legs must get its legs back from
  // the chair. (With other chairs in the library their legs may come first, and the source's
  // are then dropped as duplicates, as they should be.)
  const Built b = build_library({"Airplane"}, 3);
  Built lib = build_library({"Chair"}, 1);
  std::vector<ModelRecord> records = b.library->index().models();
  std::vector<Signature> d3, d2;
  std::vector<SuggestionModel> models;
  for (int i = 0; i < b.library->size(); ++i) {
    d3.push_back(b.library->index().d3(i));
    d2.push_back(b.library->index().d2(i));
    models.push_back(b.library->model(i));
  }
  ModelRecord chair = lib.library->index().models()[0];
  chair.id = 4;
  records.push_back(chair);
  d3.push_back(lib.library->index().d3(0));
  d2.push_back(lib.library->index().d2(0));
  models.push_back(lib.library->model(0));
  const SuggestionLibrary four(LibraryIndex::from_signatures(records, d3, d2), std::move(models));
  std::vector<std::vector<std::string>> labels = b.labels;  // per model index
  labels.push_back(lib.labels[0]);
  const Mesh q = without_label(lib.meshes[0], lib.labels[0], "leg");
  SuggestOptions o;
  o.lambda = 1.0f;
  o.models = 4;
  AnalyzeOptions ao;
  ao.sampling.count = 2000;
  const SuggestResult r = suggest(prepare_query(analyze_mesh(q, ao), o), four, o);
  bool found = false;
  for (const Suggestion& s : r.suggestions)
    if (s.model_index == 3 && label_share(labels, s, "leg") > 0.8) found = true;
  EXPECT_TRUE(found) << r.suggestions.size() << " suggestions; reason: " << r.reason;
}

TEST(Suggest, ACutThatShrinksTheBoxIsMatchedNearTheWholeShapesScale) {
  // The first chair without the part whose loss shrinks its box the most: normalized to its
  // own (smaller) box, its parts are too large for the library's chairs, and the estimate
  // (SuggestOptions::query_scale) brings it back towards the box ratio.
  const Built& b = library();
  const std::size_t chair = 3;
  const Mesh& whole = b.meshes[chair];
  float ratio = 1;
  Mesh q;
  for (const std::string& label : std::set<std::string>(b.labels[chair].begin(), b.labels[chair].end())) {
    Mesh cut = without_label(whole, b.labels[chair], label);
    if (cut.num_faces() == 0) continue;
    const float r = unit_cube_transform(whole).scale / unit_cube_transform(cut).scale;
    if (r < ratio) ratio = r, q = std::move(cut);
  }
  ASSERT_LT(ratio, 0.9f) << "no part of the chair spans its box";
  SuggestOptions on;  // the default: 5 models vote
  ASSERT_EQ(on.tuning.query_scale.models, 5);
  const SuggestResult r = suggest_for(q, on);
  // It stops short of the box ratio (0.73 for 0.57 here; see suggest/query_scale.h), but goes
  // more than half way.
  EXPECT_LT(r.query_scale, 0.97f);
  EXPECT_GE(r.query_scale, ratio - 0.05f);
  EXPECT_LT(r.query_scale - ratio, 0.5f * (1.0f - ratio)) << "box ratio " << ratio;
  EXPECT_EQ(suggest_for(whole, on).query_scale, 1.0f);
  SuggestOptions off;
  off.tuning.query_scale.models = 0;
  EXPECT_EQ(suggest_for(q, off).query_scale, 1.0f);
}

TEST(Suggest, ModelReportsListEverySegmentScoreMostNovelFirst) {
  // The diagnostics of each examined model: its eligible segments in their order (order key
  // falling), every one of its suggestions among them with the same score, below the relative
  // threshold. Without the consensus the order is that of the scores.
  const Built& b = library();
  const Mesh q = without_label(b.meshes[0], b.labels[0], "wing");
  for (const float consensus : {0.0f, 0.5f}) {
    SCOPED_TRACE(consensus);
    SuggestOptions o;
    o.lambda = 1.0f;
    o.models = 3;
    o.tuning.consensus.weight = consensus;
    const SuggestResult r = suggest_for(q, o);
    ASSERT_FALSE(r.models.empty());
    int with_scores = 0;
    for (const SuggestModelReport& mr : r.models) {
      const SuggestionModel& m = b.library->model(mr.model_index);
      with_scores += !mr.segment_scores.empty();
      for (std::size_t k = 0; k < mr.segment_scores.size(); ++k) {
        const SegmentScore& sc = mr.segment_scores[k];
        ASSERT_GE(sc.segment, 0);
        ASSERT_LT(sc.segment, m.num_segments);
        EXPECT_GE(sc.score, 0.0f);
        EXPECT_GE(sc.order, 0.0f);
        EXPECT_GE(sc.relative, 0.0f);
        EXPECT_LE(sc.relative, 1.0f);
        EXPECT_GT(mr.top, 0.0f);
        EXPECT_LE(m.segment_share[static_cast<std::size_t>(sc.segment)], o.tuning.max_segment_share);
        if (k > 0) {
          EXPECT_GE(mr.segment_scores[k - 1].order, sc.order);
          if (consensus == 0) {
            EXPECT_LE(mr.segment_scores[k - 1].score, sc.score);
          }
        }
      }
      for (const Suggestion& s : r.suggestions) {
        if (s.model_index != mr.model_index) continue;
        const auto it = std::find_if(mr.segment_scores.begin(), mr.segment_scores.end(), [&](const SegmentScore& p) { return p.segment == s.segment; });
        ASSERT_NE(it, mr.segment_scores.end()) << s.id;
        EXPECT_FLOAT_EQ(it->score, s.score);
        EXPECT_LT(it->relative, o.tuning.relative_threshold);
        EXPECT_FLOAT_EQ(s.novelty, 1.0f - it->relative);
      }
    }
    EXPECT_GT(with_scores, 0);
  }
}

TEST(Suggest, RemovalGainIsLargestForTheSegmentTheQueryLacks) {
  // A query that is exactly a library model's samples without one segment: removing that
  // segment from the model makes the two identical (gain 1 - base similarity, the largest
  // possible); removing any other segment cannot do as well.
  const Built& b = library();
  const SuggestionModel& m = b.library->model(3);
  SuggestOptions o;
  o.tuning.removal_stride = 1;  // the same samples on both sides
  int lacking = -1;
  for (int s = 0; s < m.num_segments && lacking < 0; ++s)
    if (m.segment_share[static_cast<std::size_t>(s)] > 0.05f && m.segment_share[static_cast<std::size_t>(s)] < 0.3f) lacking = s;
  ASSERT_GE(lacking, 0);
  SampleSet q;
  std::vector<int> keep;
  for (int i = 0; i < m.samples.size(); ++i)
    if (m.sample_segment[static_cast<std::size_t>(i)] != lacking) keep.push_back(i);
  q.P.resize(static_cast<Eigen::Index>(keep.size()), 3);
  q.N.resize(static_cast<Eigen::Index>(keep.size()), 3);
  for (std::size_t k = 0; k < keep.size(); ++k) {
    q.P.row(static_cast<Eigen::Index>(k)) = m.samples.P.row(keep[k]);
    q.N.row(static_cast<Eigen::Index>(k)) = m.samples.N.row(keep[k]);
    q.sdf.push_back(m.samples.sdf[static_cast<std::size_t>(keep[k])]);
    q.face.push_back(m.samples.face[static_cast<std::size_t>(keep[k])]);
  }
  const std::vector<float> gain = removal_gains(q, m, o.tuning);
  ASSERT_EQ(gain.size(), static_cast<std::size_t>(m.num_segments));
  const float base = signature_similarity(removal_d3(q, 1), removal_d3(m.samples, 1));
  EXPECT_LT(base, 0.999f);
  EXPECT_NEAR(gain[static_cast<std::size_t>(lacking)], 1.0f - base, 1e-3f);
  for (int s = 0; s < m.num_segments; ++s)
    if (s != lacking) {
      EXPECT_LT(gain[static_cast<std::size_t>(s)], gain[static_cast<std::size_t>(lacking)]) << "segment " << s;
    }
  // Off (stride < 1), or a query without SDF values: no gains.
  o.tuning.removal_stride = 0;
  for (float g : removal_gains(q, m, o.tuning)) EXPECT_EQ(g, 0.0f);
  q.sdf.clear();
  for (float g : removal_gains(q, m)) EXPECT_EQ(g, 0.0f);
}

TEST(Suggest, PartialRetrievalWalksTheModelWithTheLargestRemovalGainFirstFromTheWholeLibrary) {
  // With a dominant partial_weight the walk starts at the model whose removal of one segment
  // brings it closest to the query; with 0 at the model of highest D3 similarity.
  const Built& b = library();
  const Mesh q = without_label(b.meshes[3], b.labels[3], "leg");
  AnalyzeOptions ao;
  ao.sampling.count = 2000;
  const ShapeAnalysis qa = analyze_mesh(q, ao);
  SuggestOptions o;
  o.lambda = 1.0f;  // walk in relevance order
  o.models = 1;
  o.tuning.partial_weight = 1e4f;
  int best = -1;
  float best_lift = 0;
  for (int i = 0; i < b.library->size(); ++i) {
    float lift = 0;
    for (float g : removal_gains(qa.samples, b.library->model(i), o.tuning)) lift = std::max(lift, g);
    if (lift > best_lift) {
      best_lift = lift;
      best = i;
    }
  }
  ASSERT_GE(best, 0) << "no model gains from losing a segment";
  const SuggestQuery prepared = prepare_query(qa, o);
  const SuggestResult on = suggest(prepared, *b.library, o);
  ASSERT_FALSE(on.models.empty());
  EXPECT_EQ(on.models[0].model_index, best);
  o.tuning.partial_weight = 0;
  const SuggestResult off = suggest(prepared, *b.library, o);
  ASSERT_FALSE(off.models.empty());
  const std::vector<float> sim = b.library->index().scan(qa.d3);
  const int nearest = static_cast<int>(std::max_element(sim.begin(), sim.end()) - sim.begin());
  EXPECT_EQ(off.models[0].model_index, nearest);
  EXPECT_NE(best, nearest);  // on this fixture the two orders differ, so both checks bite
  // The lift ranks the whole library, not only the max_models_scanned D3-nearest: with a single
  // model scanned the walk is still at `best`, not at `nearest`.
  o.tuning.partial_weight = 1e4f;
  o.tuning.max_models_scanned = 1;
  const SuggestResult one = suggest(prepared, *b.library, o);
  ASSERT_EQ(one.models.size(), 1u);
  EXPECT_EQ(one.models[0].model_index, best);
}

TEST(SuggestionLibrary, InMemoryModelsBringTheirRemovalSignatures) {
  const Built& b = library();
  const SuggestionLibrary& lib = *b.library;
  ASSERT_GE(lib.size(), 2);
  EXPECT_EQ(lib.without_removal(), 1);  // only model 0 came without them
  for (int i : {0, 1}) {
    const SuggestionModel& m = lib.model(i);
    EXPECT_FALSE(m.removal) << "taken over by the library";
    const auto kept = lib.removal(i, RemovalOptions{});
    ASSERT_TRUE(kept);
    EXPECT_EQ(kept.get(), lib.removal(i, RemovalOptions{}).get());
    const RemovalSignatures direct = removal_signatures(m.samples, m.sample_segment);
    ASSERT_EQ(kept->d3.size(), direct.d3.size());
    for (std::size_t k = 0; k < direct.d3.size(); ++k) {
      ASSERT_EQ(kept->d3[k].empty(), direct.d3[k].empty()) << k;
      if (!direct.d3[k].empty()) {
        EXPECT_FLOAT_EQ(signature_similarity(kept->d3[k], direct.d3[k]), 1.0f) << k;
      }
    }
  }
}

TEST(Suggest, IdenticalShapeGetsNoSuggestionsFromItself) {
  const Built& b = library();
  SuggestOptions o;
  o.lambda = 1.0f;
  o.models = 1;
  o.tuning.max_models_scanned = 1;  // only the best match, which is the shape itself
  const SuggestResult r = suggest_for(b.meshes[4], o);
  ASSERT_FALSE(r.models.empty());
  EXPECT_EQ(r.models[0].model_index, 4);
  EXPECT_EQ(r.models[0].suggestions, 0);
  EXPECT_FALSE(r.reason.empty());
}

TEST(Suggest, FeedbackChangesTheRanking) {
  const Built& b = library();
  const Mesh q = without_label(b.meshes[0], b.labels[0], "wing");
  SuggestOptions o;
  o.models = 6;
  const SuggestResult base = suggest_for(q, o);
  ASSERT_GE(base.suggestions.size(), 2u);
  const Suggestion& last = base.suggestions.back();
  // More like the last one: it (or one like it) rises.
  SuggestOptions more = o;
  more.more_like = {last.id};
  const SuggestResult rm = suggest_for(q, more);
  int pos = -1;
  for (std::size_t k = 0; k < rm.suggestions.size(); ++k)
    if (rm.suggestions[k].id == last.id) pos = static_cast<int>(k);
  ASSERT_GE(pos, 0);
  EXPECT_LT(pos, static_cast<int>(base.suggestions.size()) - 1);
  // Fewer like the first one: it is gone.
  SuggestOptions fewer = o;
  fewer.fewer_like = {base.suggestions.front().id};
  const SuggestResult rf = suggest_for(q, fewer);
  for (const Suggestion& s : rf.suggestions) EXPECT_NE(s.id, base.suggestions.front().id);
}

TEST(Suggest, AModelWhoseBestCandidateRepeatsAnEarlierSuggestionGivesNothing) {
  // The first chair twice: the copy's most novel candidate is the first copy's, so the copy
  // gives nothing (and says which suggestion it repeats) unless skip_repeating_models is off,
  // when it goes on to its next candidates as the paper's duplicate test alone would.
  const Built& b = library();
  const int chair = 3;  // Airplane x3, then Chair x3
  std::vector<ModelRecord> records;
  std::vector<Signature> d3, d2;
  std::vector<SuggestionModel> models;
  for (int k = 0; k < 2; ++k) {
    ModelRecord rec = b.library->index().models()[chair];
    rec.id = k + 1;
    records.push_back(rec);
    d3.push_back(b.library->index().d3(chair));
    d2.push_back(b.library->index().d2(chair));
    models.push_back(b.library->model(chair));
  }
  const SuggestionLibrary twice(LibraryIndex::from_signatures(records, d3, d2), std::move(models));
  AnalyzeOptions ao;
  ao.sampling.count = 2000;
  SuggestOptions on;
  on.models = 2;
  on.lambda = 1.0f;
  on.max_per_model = 1;  // the copy's next candidate is then not a duplicate of the page
  SuggestOptions off = on;
  off.tuning.skip_repeating_models = false;
  const SuggestQuery q = prepare_query(analyze_mesh(without_label(b.meshes[chair], b.labels[chair], "leg"), ao), on);
  const SuggestResult r_on = suggest(q, twice, on), r_off = suggest(q, twice, off);
  ASSERT_EQ(r_on.models.size(), 2u);
  ASSERT_EQ(r_on.suggestions.size(), 1u);
  EXPECT_EQ(r_on.models[0].suggestions, 1);
  EXPECT_TRUE(r_on.models[0].repeats.empty());
  EXPECT_EQ(r_on.models[1].suggestions, 0);
  EXPECT_EQ(r_on.models[1].repeats, r_on.suggestions[0].id);
  // Off: the copy's report repeats nothing, and it gives its second candidate when it has one.
  ASSERT_EQ(r_off.models.size(), 2u);
  EXPECT_TRUE(r_off.models[1].repeats.empty());
  int below = 0;
  for (const SegmentScore& sc : r_off.models[1].segment_scores) below += sc.relative < off.tuning.relative_threshold;
  ASSERT_GE(below, 2) << "the chair without its legs should have more than one candidate";
  EXPECT_EQ(r_off.models[1].suggestions, 1);
  ASSERT_EQ(r_off.suggestions.size(), 2u);
  EXPECT_NE(r_off.suggestions[0].segment, r_off.suggestions[1].segment);
}

TEST(Suggest, AModelWithoutAClearlyMissingPartGivesNothing) {
  // SuggestOptions::model_threshold: a model gives suggestions only when its most novel
  // candidate (the first of its report's segment scores below relative_threshold) is below it.
  // The threshold is put between the models' own first candidates, so some give and some do not.
  const Built& b = library();
  const int chair = 3;  // Airplane x3, then Chair x3
  const Mesh q = without_label(b.meshes[chair], b.labels[chair], "leg");
  SuggestOptions o;
  o.models = 6;
  o.lambda = 1.0f;
  o.tuning.model_threshold = 1.0f;  // off
  auto front = [&](const SuggestModelReport& mr) {
    for (const SegmentScore& sc : mr.segment_scores)
      if (sc.relative < o.tuning.relative_threshold) return sc.relative;
    return -1.0f;
  };
  const SuggestResult all = suggest_for(q, o);
  for (const SuggestModelReport& mr : all.models) EXPECT_FALSE(mr.unclear) << "off, yet model " << mr.model_index;
  float lo = 2, hi = -1;
  for (const SuggestModelReport& mr : all.models)
    if (mr.suggestions > 0) {
      lo = std::min(lo, front(mr));
      hi = std::max(hi, front(mr));
    }
  ASSERT_LT(lo, hi) << "the models' most novel candidates should differ";
  o.tuning.model_threshold = 0.5f * (lo + hi);
  const SuggestResult r = suggest_for(q, o);
  int gave = 0, rejected = 0;
  for (const SuggestModelReport& mr : r.models) {
    const float f = front(mr);
    if (f < 0 || !mr.repeats.empty()) continue;
    if (f >= o.tuning.model_threshold) {
      EXPECT_EQ(mr.suggestions, 0) << "model " << mr.model_index << " first candidate " << f;
      EXPECT_TRUE(mr.unclear) << "model " << mr.model_index;
      ++rejected;
    } else {
      EXPECT_GT(mr.suggestions, 0) << "model " << mr.model_index << " first candidate " << f;
      EXPECT_FALSE(mr.unclear) << "model " << mr.model_index;
      ++gave;
    }
  }
  EXPECT_GT(gave, 0);
  EXPECT_GT(rejected, 0);
  for (const Suggestion& s : r.suggestions) EXPECT_LT(1.0f - s.novelty, o.tuning.relative_threshold);
}

TEST(Suggest, BadIdsAndEmptyLibrary) {
  const Built& b = library();
  EXPECT_THROW(parse_suggestion_id("nonsense", *b.library), InputError);
  EXPECT_THROW(parse_suggestion_id("999.0", *b.library), InputError);
  EXPECT_THROW(parse_suggestion_id("1.999", *b.library), InputError);
  EXPECT_THROW(parse_suggestion_id("1.", *b.library), InputError);
  EXPECT_EQ(parse_suggestion_id("2.0", *b.library).first, 1);
  SuggestOptions o;
  o.more_like = {"42.7"};
  EXPECT_THROW(suggest_for(b.meshes[0], o), InputError);
  const SuggestionLibrary empty(LibraryIndex::from_signatures({}, {}, {}), {});
  AnalyzeOptions ao;
  ao.sampling.count = 500;
  const SuggestResult r = suggest(prepare_query(analyze_mesh(b.meshes[0], ao)), empty);
  EXPECT_TRUE(r.suggestions.empty());
  EXPECT_FALSE(r.reason.empty());
}

// ---------------------------------------------------------------------------------------------
// Bad and degenerate input: each gives a clear answer (suggestions, or none with a reason).

namespace {

SuggestionLibrary single_model_library(const Built& b, int i) {
  std::vector<ModelRecord> records = {b.library->index().models()[static_cast<std::size_t>(i)]};
  return SuggestionLibrary(LibraryIndex::from_signatures(records, {b.library->index().d3(i)}, {b.library->index().d2(i)}),
                           {b.library->model(i)});
}

Mesh flat_quad() {
  Mesh q;
  q.V.resize(4, 3);
  q.V << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0;
  q.F.resize(2, 3);
  q.F << 0, 1, 2, 0, 2, 3;
  q.face_node.assign(2, 0);
  q.nodes = {"quad"};
  return q;
}

}  // namespace

TEST(Suggest, QueryWithFewerFacesThanSamples) {
  // A tetrahedron: 4 faces, 2000 samples. The pipeline samples it like any shape.
  Mesh q;
  q.V.resize(4, 3);
  q.V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  q.F.resize(4, 3);
  q.F << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  q.face_node.assign(4, 0);
  q.nodes = {"tet"};
  ASSERT_LT(q.num_faces(), 2000);
  const SuggestResult r = suggest_for(q);
  EXPECT_FALSE(r.models.empty());
  EXPECT_TRUE(!r.suggestions.empty() || !r.reason.empty());
  for (const Suggestion& s : r.suggestions) {
    EXPECT_FALSE(s.faces.empty());
    EXPECT_GE(s.novelty, 0.0f);
    EXPECT_LE(s.novelty, 1.0f);
  }
}

TEST(Suggest, SingleFlatQuadQuery) {
  // No volume: SDF rays find no opposite side. Still an answer, never a crash.
  const SuggestResult r = suggest_for(flat_quad());
  EXPECT_TRUE(!r.suggestions.empty() || !r.reason.empty());
  for (const Suggestion& s : r.suggestions) EXPECT_GE(s.rank, 1);
}

TEST(Suggest, LibraryWithOneModel) {
  const Built& b = library();
  // Index 3 is the first chair (Airplane x3, then Chair x3).
  const SuggestionLibrary one = single_model_library(b, 3);
  SuggestOptions o;
  AnalyzeOptions ao;
  ao.sampling.count = 2000;
  // The chair without its legs gets its legs back from the only model...
  const SuggestResult r = suggest(prepare_query(analyze_mesh(without_label(b.meshes[3], b.labels[3], "leg"), ao), o), one, o);
  ASSERT_EQ(r.models.size(), 1u);
  bool legs = false;
  for (const Suggestion& s : r.suggestions) {
    EXPECT_EQ(s.model_index, 0);
    legs = legs || label_share({b.labels[3]}, s, "leg") > 0.8;
  }
  EXPECT_TRUE(legs) << r.suggestions.size() << " suggestions; " << r.reason;
  // ... and the whole chair gets nothing from itself.
  const SuggestResult same = suggest(prepare_query(analyze_mesh(b.meshes[3], ao), o), one, o);
  EXPECT_TRUE(same.suggestions.empty());
  EXPECT_FALSE(same.reason.empty());
  // Leaving the only model out leaves nothing to suggest from.
  o.exclude_model = one.index().models()[0].id;
  const SuggestResult none = suggest(prepare_query(analyze_mesh(b.meshes[0], ao), o), one, o);
  EXPECT_TRUE(none.suggestions.empty());
  EXPECT_FALSE(none.reason.empty());
}

TEST(Suggest, LibraryWhoseModelsHaveNoSegmentsYet) {
  const Built& b = library();
  std::vector<SuggestionModel> models;
  for (int i = 0; i < b.library->size(); ++i) {
    SuggestionModel m = b.library->model(i);
    m.face_segment.clear();
    m.sample_segment.clear();
    finish_segment_stats(m);
    ASSERT_EQ(m.num_segments, 0);
    models.push_back(std::move(m));
  }
  std::vector<Signature> d3, d2;
  for (int i = 0; i < b.library->size(); ++i) {
    d3.push_back(b.library->index().d3(i));
    d2.push_back(b.library->index().d2(i));
  }
  const SuggestionLibrary unsegmented(LibraryIndex::from_signatures(b.library->index().models(), d3, d2), std::move(models));
  AnalyzeOptions ao;
  ao.sampling.count = 2000;
  const SuggestResult r =
      suggest(prepare_query(analyze_mesh(without_label(b.meshes[3], b.labels[3], "leg"), ao)), unsegmented);
  EXPECT_TRUE(r.suggestions.empty());
  EXPECT_NE(r.reason.find("segment"), std::string::npos) << r.reason;
  // Feedback ids name segments, which these models do not have.
  SuggestOptions o;
  o.more_like = {"1.0"};
  EXPECT_THROW(suggest(prepare_query(analyze_mesh(b.meshes[0], ao), o), unsegmented, o), InputError);
}

TEST(Suggest, NonexistentSuggestionIdIsAClearError) {
  const Built& b = library();
  SuggestOptions o;
  o.fewer_like = {"12345.0"};
  try {
    suggest_for(b.meshes[0], o);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("12345.0"), std::string::npos) << e.what();
  }
}

TEST(Suggest, ResultDoesNotDependOnThreads) {
  const Built& b = library();
  const Mesh q = without_label(b.meshes[0], b.labels[0], "wing");
  SuggestOptions one;
  one.threads = 1;
  SuggestOptions two = one;
  two.threads = 2;
  const SuggestResult r1 = suggest_for(q, one), r2 = suggest_for(q, two);
  ASSERT_EQ(r1.suggestions.size(), r2.suggestions.size());
  for (std::size_t k = 0; k < r1.suggestions.size(); ++k) EXPECT_EQ(r1.suggestions[k].id, r2.suggestions[k].id);
}

TEST(Suggest, StreamsEachModelInWalkOrder) {
  const Built& b = library();
  const Mesh q = without_label(b.meshes[0], b.labels[0], "wing");
  std::vector<int> ranks;
  std::size_t streamed = 0;
  AnalyzeOptions ao;
  ao.sampling.count = 2000;
  SuggestOptions o;
  const SuggestResult r = suggest(prepare_query(analyze_mesh(q, ao), o), *b.library, o,
                                  [&](const SuggestModelReport& m, const std::vector<Suggestion>& s) {
                                    ranks.push_back(m.model_rank);
                                    streamed += s.size();
                                    EXPECT_EQ(static_cast<int>(s.size()), m.suggestions);
                                  });
  ASSERT_EQ(ranks.size(), r.models.size());
  for (std::size_t k = 0; k < ranks.size(); ++k) EXPECT_EQ(ranks[k], static_cast<int>(k) + 1);
  EXPECT_EQ(streamed, r.suggestions.size());
}
