#include "search/correspondence.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <thread>

#include "core/error.h"
#include "descriptors/shape_diameter.h"
#include "geometry/normalize.h"
#include "io/load_mesh.h"
#include "sampling/sample_surface.h"
#include "sdf_samples.h"
#include "test_util.h"

namespace inspire {
namespace {

LocalSignatures signatures_of(const Mesh& mesh, int n, std::uint64_t seed) {
  const SampleSet s = test::sdf_samples(mesh, n, seed);
  LocalSignatureOptions lo;
  lo.threads = 1;
  return compute_local_signatures(s, lo).signatures;
}

// A "query" (box and ball) and a "library model" that has one more part (a second box).
Mesh query_mesh() {
  return test::merge(test::make_box(Vec3(0.05f, 0.3f, 0.3f), Vec3(0.45f, 0.7f, 0.7f)),
                     test::make_sphere(Vec3(0.72f, 0.5f, 0.5f), 0.2f, 3));
}
Mesh model_mesh() {
  return test::merge(query_mesh(), test::make_box(Vec3(0.6f, 0.1f, 0.1f), Vec3(0.95f, 0.25f, 0.3f)));
}

struct Compared {
  double recall = 0;    // share of samples whose approximate score equals the exact maximum
  double rel_error = 0; // mean (exact - approx) / exact
  bool never_above = true;
};

Compared compare(const CorrespondenceResult& ex, const CorrespondenceResult& ap) {
  Compared c;
  const size_t n = ex.score.size();
  for (size_t i = 0; i < n; ++i) {
    c.recall += ap.score[i] >= ex.score[i];
    c.rel_error += (ex.score[i] - ap.score[i]) / ex.score[i];
    c.never_above &= ap.score[i] <= ex.score[i];
  }
  c.recall /= static_cast<double>(n);
  c.rel_error /= static_cast<double>(n);
  return c;
}

class CorrespondenceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    query_ = new LocalSignatures(signatures_of(query_mesh(), 1200, 1));
    model_ = new LocalSignatures(signatures_of(model_mesh(), 1000, 2));
    exact_ = new CorrespondenceResult(correspondence_exact(*model_, *query_, 2));
  }
  static void TearDownTestSuite() {
    delete query_;
    delete model_;
    delete exact_;
  }
  static LocalSignatures* query_;
  static LocalSignatures* model_;
  static CorrespondenceResult* exact_;
};
LocalSignatures* CorrespondenceTest::query_ = nullptr;
LocalSignatures* CorrespondenceTest::model_ = nullptr;
CorrespondenceResult* CorrespondenceTest::exact_ = nullptr;

TEST_F(CorrespondenceTest, ExactIsTheMaximumOverQuerySamples) {
  ASSERT_EQ(exact_->score.size(), static_cast<size_t>(model_->size()));
  ASSERT_EQ(exact_->best_match.size(), static_cast<size_t>(model_->size()));
  for (int i = 0; i < model_->size(); i += 53) {
    float best = -1;
    int bj = -1;
    for (int j = 0; j < query_->size(); ++j) {
      const float v = correspondence(*model_, i, *query_, j);
      if (v > best) {
        best = v;
        bj = j;
      }
    }
    EXPECT_EQ(exact_->score[static_cast<size_t>(i)], best);
    EXPECT_EQ(exact_->best_match[static_cast<size_t>(i)], bj);  // lowest index on ties
  }
  for (float v : exact_->score) {
    EXPECT_GT(v, 0.0f);
    EXPECT_LE(v, 1.0f);
  }
}

TEST_F(CorrespondenceTest, ExactSelfMatchIsPerfect) {
  const CorrespondenceResult self = correspondence_exact(*query_, *query_, 1);
  for (size_t i = 0; i < self.score.size(); ++i) {
    EXPECT_FLOAT_EQ(self.score[i], 1.0f);
    EXPECT_LE(self.best_match[i], static_cast<int>(i));  // itself, or an identical earlier sample
  }
}

TEST_F(CorrespondenceTest, PartsTheQueryLacksScoreLower) {
  // The extra box of the library model has no counterpart in the query: its samples' scores
  // are lower on average than those of the shared parts.
  SampleSurfaceOptions so;
  so.count = 1000;
  so.seed = 2;
  const SampleSet s = sample_surface(model_mesh(), so);
  double extra = 0, shared = 0;
  int ne = 0, ns = 0;
  for (int i = 0; i < s.size(); ++i) {
    const Vec3 p = s.P.row(i).transpose();
    const bool in_extra = p.x() > 0.59f && p.y() < 0.26f && p.z() < 0.31f;
    (in_extra ? extra : shared) += exact_->score[static_cast<size_t>(i)];
    (in_extra ? ne : ns)++;
  }
  ASSERT_GT(ne, 20);
  EXPECT_LT(extra / ne, shared / ns - 0.03);
}

TEST_F(CorrespondenceTest, ApproximateMatchesExact) {
  const CorrespondenceIndex index(*query_);
  CorrespondenceStats st;
  const CorrespondenceResult ap = index.match(*model_, &st);
  ASSERT_EQ(ap.score.size(), exact_->score.size());
  const Compared c = compare(*exact_, ap);
  EXPECT_TRUE(c.never_above);  // every approximate score is an exact cor of some query sample
  EXPECT_GE(c.recall, 0.9);
  EXPECT_LE(c.rel_error, 0.02);
  EXPECT_EQ(st.exact_pairs, static_cast<long long>(model_->size()) * index.options().candidates);
  EXPECT_GE(st.project_ms, 0.0);
  // The reported best match attains the reported score.
  for (int i = 0; i < model_->size(); i += 17)
    EXPECT_EQ(correspondence(*model_, i, *query_, ap.best_match[static_cast<size_t>(i)]), ap.score[static_cast<size_t>(i)]);
}

TEST_F(CorrespondenceTest, EveryInstructionSetPathAgrees) {
  std::vector<CorrespondenceResult> results;
  for (int path = 0; path < 4; ++path) {
    CorrespondenceIndexOptions o;
    if (path == 1) o.int8_scan = false;               // float AVX-512 scan (where available)
    if (path == 2) o.simd = CorrespondenceSimd::kAvx2;
    if (path == 3) o.simd = CorrespondenceSimd::kScalar;
    const CorrespondenceIndex index(*query_, o);
    results.push_back(index.match(*model_));
    const Compared c = compare(*exact_, results.back());
    EXPECT_TRUE(c.never_above) << "path " << path;
    EXPECT_GE(c.recall, 0.9) << "path " << path;
  }
  // The float paths compute the same approximation: nearly identical picks.
  int same = 0;
  for (size_t i = 0; i < results[2].score.size(); ++i) same += results[2].score[i] == results[3].score[i];
  EXPECT_GE(same, 0.98 * static_cast<double>(results[2].score.size()));
}

TEST_F(CorrespondenceTest, MoreCandidatesNeverHurt) {
  CorrespondenceIndexOptions few, many;
  few.candidates = 4;
  many.candidates = 64;  // beyond the register top-32: the buffered selection
  const Compared a = compare(*exact_, CorrespondenceIndex(*query_, few).match(*model_));
  const Compared b = compare(*exact_, CorrespondenceIndex(*query_, many).match(*model_));
  EXPECT_GE(b.recall, a.recall);
  EXPECT_GE(b.recall, 0.97);
  EXPECT_LE(b.rel_error, a.rel_error);
}

TEST_F(CorrespondenceTest, FeatureMapOrdersAllWork) {
  for (int order = 0; order <= 3; ++order) {
    CorrespondenceIndexOptions o;
    o.feature_order = order;
    const Compared c = compare(*exact_, CorrespondenceIndex(*query_, o).match(*model_));
    EXPECT_GE(c.recall, 0.8) << "order " << order;
    EXPECT_LE(c.rel_error, 0.03) << "order " << order;
  }
}

TEST_F(CorrespondenceTest, DeterministicAcrossThreadsAndCalls) {
  const CorrespondenceIndex index(*query_);
  const CorrespondenceResult a = index.match(*model_);
  CorrespondenceIndexOptions par;
  par.threads = 2;
  const CorrespondenceResult b = CorrespondenceIndex(*query_, par).match(*model_);
  EXPECT_EQ(a.score, b.score);
  EXPECT_EQ(a.best_match, b.best_match);
  // match() is const and safe to call concurrently.
  CorrespondenceResult c, d;
  std::thread t1([&] { c = index.match(*model_); });
  std::thread t2([&] { d = index.match(*model_); });
  t1.join();
  t2.join();
  EXPECT_EQ(c.score, a.score);
  EXPECT_EQ(d.best_match, a.best_match);
}

TEST_F(CorrespondenceTest, SmallQueriesAreExact) {
  // A query with fewer samples than candidates: every query sample is re-ranked exactly.
  LocalSignatures small(query_->layout(), 10);
  for (int t = 0; t < 10; ++t) std::copy_n(query_->row(t * 100), query_->stride(), small.mutable_row(t));
  const CorrespondenceResult ex = correspondence_exact(*model_, small);
  const CorrespondenceResult ap = CorrespondenceIndex(small).match(*model_);
  EXPECT_EQ(ap.score, ex.score);
  EXPECT_EQ(ap.best_match, ex.best_match);
}

TEST_F(CorrespondenceTest, BoundedRerankChangesNoResult) {
  // With as many candidates as query samples every query sample is re-ranked: the exact bound
  // that dismisses candidates without reading their finest spin level must then reproduce the
  // exact all-pairs result bit for bit, on every instruction-set path of the re-rank.
  LocalSignatures q(query_->layout(), 300);
  for (int t = 0; t < 300; ++t) std::copy_n(query_->row(t * 4), query_->stride(), q.mutable_row(t));
  const CorrespondenceResult ex = correspondence_exact(*model_, q);
  for (int path = 0; path < 3; ++path) {
    CorrespondenceIndexOptions o;
    o.candidates = o.rerank_min = 300;
    if (path == 1) o.simd = CorrespondenceSimd::kAvx2;
    if (path == 2) o.simd = CorrespondenceSimd::kScalar;
    CorrespondenceStats st;
    const CorrespondenceResult ap = CorrespondenceIndex(q, o).match(*model_, &st);
    EXPECT_EQ(ap.score, ex.score) << "path " << path;
    EXPECT_EQ(ap.best_match, ex.best_match) << "path " << path;
    EXPECT_EQ(st.exact_pairs, 300LL * model_->size()) << "path " << path;
  }
}

TEST_F(CorrespondenceTest, SubspaceFitOnASubsetStillWorks) {
  // The subspaces fitted on all query samples or on a subset.
  CorrespondenceIndexOptions all, sub;
  all.fit_samples = 0;
  sub.fit_samples = 256;
  const Compared a = compare(*exact_, CorrespondenceIndex(*query_, all).match(*model_));
  const Compared b = compare(*exact_, CorrespondenceIndex(*query_, sub).match(*model_));
  EXPECT_TRUE(a.never_above);
  EXPECT_TRUE(b.never_above);
  EXPECT_GE(a.recall, 0.9);
  EXPECT_GE(b.recall, 0.85);
  EXPECT_LE(b.rel_error, 0.03);
}

TEST_F(CorrespondenceTest, BorrowedSubspacesOfTheSameQueryGiveTheSameResults) {
  // Placing a query in its own index's subspaces makes the very same index.
  const CorrespondenceIndex fresh(*query_);
  const CorrespondenceIndex borrowed(*query_, fresh);
  const CorrespondenceResult a = fresh.match(*model_), b = borrowed.match(*model_);
  EXPECT_EQ(a.score, b.score);
  EXPECT_EQ(a.best_match, b.best_match);
  EXPECT_EQ(borrowed.options().candidates, fresh.options().candidates);
}

TEST_F(CorrespondenceTest, BorrowedSubspacesServeAnotherQuery) {
  // The model placed in the query's subspaces (another shape, other features) still finds the
  // exact best matches nearly as often as an index fitted to it; every score stays exact.
  const CorrespondenceIndex basis(*query_);
  const CorrespondenceIndex own(*model_);
  const CorrespondenceIndex borrowed(*model_, basis);
  const CorrespondenceResult ex = correspondence_exact(*query_, *model_, 2);
  const CorrespondenceResult br = borrowed.match(*query_);
  const Compared a = compare(ex, own.match(*query_));
  const Compared b = compare(ex, br);
  EXPECT_TRUE(b.never_above);
  EXPECT_GE(a.recall, 0.9);
  EXPECT_GE(b.recall, 0.85);
  EXPECT_LE(b.rel_error, 0.03);
  // Best matches index the new query (the model), and attain their scores.
  for (int i = 0; i < query_->size(); i += 37) {
    const int q = br.best_match[static_cast<size_t>(i)];
    ASSERT_GE(q, 0);
    ASSERT_LT(q, model_->size());
    EXPECT_EQ(correspondence(*query_, i, *model_, q), br.score[static_cast<size_t>(i)]);
  }
}

TEST_F(CorrespondenceTest, BorrowedSubspacesHandleEmptyAndMismatchedInputs) {
  const LocalSignatures empty(query_->layout(), 0);
  // An empty basis has nothing to lend: the index is fitted anew.
  const CorrespondenceIndex none(empty);
  const Compared c = compare(*exact_, CorrespondenceIndex(*query_, none).match(*model_));
  EXPECT_GE(c.recall, 0.9);
  // An empty query in a real basis matches nothing.
  const CorrespondenceIndex basis(*query_);
  const CorrespondenceResult r = CorrespondenceIndex(empty, basis).match(*model_);
  for (int v : r.best_match) EXPECT_EQ(v, -1);
  // Signatures of other settings are refused.
  LocalSignatures::Layout other = query_->layout();
  other.radius *= 2;
  EXPECT_THROW(CorrespondenceIndex(LocalSignatures(other, 5), basis), InputError);
}

TEST_F(CorrespondenceTest, EmptyInputs) {
  const LocalSignatures empty(query_->layout(), 0);
  const CorrespondenceIndex none(empty);
  const CorrespondenceResult r = none.match(*model_);
  ASSERT_EQ(r.score.size(), static_cast<size_t>(model_->size()));
  for (size_t i = 0; i < r.score.size(); ++i) {
    EXPECT_EQ(r.score[i], 0.0f);
    EXPECT_EQ(r.best_match[i], -1);
  }
  EXPECT_TRUE(CorrespondenceIndex(*query_).match(empty).score.empty());
  EXPECT_TRUE(correspondence_exact(empty, *query_).score.empty());
  const CorrespondenceResult e = correspondence_exact(*model_, empty);
  for (int v : e.best_match) EXPECT_EQ(v, -1);
}

TEST_F(CorrespondenceTest, BadInputThrows) {
  LocalSignatures::Layout other = query_->layout();
  other.radius *= 2;
  const LocalSignatures different(other, 5);
  EXPECT_THROW(correspondence_exact(different, *query_), InputError);
  const CorrespondenceIndex index(*query_);
  EXPECT_THROW(index.match(different), InputError);
  CorrespondenceIndexOptions o;
  o.candidates = 0;
  EXPECT_THROW(CorrespondenceIndex(*query_, o), InputError);
  o = {};
  o.spin_dims = 0;
  EXPECT_THROW(CorrespondenceIndex(*query_, o), InputError);
  o = {};
  o.feature_order = 4;
  EXPECT_THROW(CorrespondenceIndex(*query_, o), InputError);
  o = {};
  o.feature_period = 0;
  EXPECT_THROW(CorrespondenceIndex(*query_, o), InputError);
  o = {};
  o.threads = -1;
  EXPECT_THROW(CorrespondenceIndex(*query_, o), InputError);
}

TEST(CorrespondenceReal, ApproximateMatchesExactOnLpsb) {
  const auto dir = test::lpsb_dir();
  if (!dir) GTEST_SKIP() << "LPSB data absent";
  auto load = [&](const char* cls, const char* id) {
    Mesh m = load_mesh(*dir / cls / id).mesh;
    normalize_to_unit_cube(m);
    return signatures_of(m, 3000, 1);
  };
  const LocalSignatures q = load("FourLeg", "381.off"), p = load("FourLeg", "383.off");
  const CorrespondenceResult ex = correspondence_exact(p, q, 2);
  const Compared c = compare(ex, CorrespondenceIndex(q).match(p));
  EXPECT_TRUE(c.never_above);
  EXPECT_GE(c.recall, 0.9);
  EXPECT_LE(c.rel_error, 0.02);
}

}  // namespace
}  // namespace inspire
