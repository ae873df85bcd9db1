#include "synth/generator.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "core/error.h"
#include "synth/off_writer.h"
#include "synth/primitives.h"

namespace inspire {
namespace {

namespace fs = std::filesystem;

std::string read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Minimal OFF parser (independent of the writer): triangles only.
bool parse_off(const std::string& text, Mesh& m, std::string& error) {
  std::istringstream in(text);
  std::string magic;
  long long nv = -1, nf = -1, ne = -1;
  if (!(in >> magic) || magic != "OFF") return error = "missing OFF header", false;
  if (!(in >> nv >> nf >> ne) || nv <= 0 || nf <= 0) return error = "bad counts", false;
  m.V.resize(nv, 3);
  for (long long i = 0; i < nv; ++i)
    if (!(in >> m.V(i, 0) >> m.V(i, 1) >> m.V(i, 2))) return error = "truncated vertices", false;
  m.F.resize(nf, 3);
  for (long long f = 0; f < nf; ++f) {
    int k = 0;
    if (!(in >> k >> m.F(f, 0) >> m.F(f, 1) >> m.F(f, 2)) || k != 3) return error = "bad face", false;
    for (int c = 0; c < 3; ++c)
      if (m.F(f, c) < 0 || m.F(f, c) >= nv) return error = "index out of range", false;
  }
  std::string rest;
  if (in >> rest) return error = "trailing data", false;
  return true;
}

// Parses a label file into one label per face (empty string = unlabeled). Returns false when a
// face is listed twice or out of range.
bool parse_labels(const std::string& text, int num_faces, std::vector<std::string>& face_label, std::string& error) {
  face_label.assign(static_cast<size_t>(num_faces), "");
  std::istringstream in(text);
  std::string name, indices;
  while (std::getline(in, name)) {
    if (name.empty()) return error = "empty label line", false;
    if (!std::getline(in, indices)) return error = "label without index line", false;
    std::istringstream is(indices);
    long long f;
    while (is >> f) {
      if (f < 1 || f > num_faces) return error = "face index out of range", false;
      auto& slot = face_label[static_cast<size_t>(f - 1)];
      if (!slot.empty()) return error = "face listed twice", false;
      slot = name;
    }
  }
  return true;
}

fs::path temp_dir(const std::string& tag) {
  const fs::path p = fs::temp_directory_path() / ("inspire_synth_" + tag + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p;
}

// The default library, generated once for the suite.
class LibraryTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(temp_dir("lib"));
    result_ = new GenerateLibraryResult(generate_library(*dir_));
    std::cout << "[ info ] generated " << result_->models.size() << " models, " << result_->total_faces
              << " faces in " << result_->seconds << " s\n";
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete result_;
  }
  static fs::path* dir_;
  static GenerateLibraryResult* result_;
};
fs::path* LibraryTest::dir_ = nullptr;
GenerateLibraryResult* LibraryTest::result_ = nullptr;

const std::map<std::string, std::set<std::string>>& vocabulary() {
  static const std::map<std::string, std::set<std::string>> v = {
      {"Airplane", {"body", "wing", "stabilizer", "rudder", "engine"}},
      {"Spaceship", {"hull", "fin", "thruster", "cockpit", "antenna"}},
      {"FourLeg", {"torso", "head", "neck", "leg", "tail", "earhorn"}},
      {"Chair", {"support", "backsupport", "leg", "arm"}},
      {"Table", {"support", "leg", "apron", "foot", "stretcher"}},
      {"Lamp", {"base", "pole", "arm", "shade"}},
      {"Vehicle", {"body", "cabin", "wheel", "spoiler"}}};
  return v;
}

TEST(Generator, KnowsAtLeastSixClasses) {
  const auto classes = generator_classes();
  EXPECT_GE(classes.size(), 6u);
  std::set<std::string> unique(classes.begin(), classes.end());
  EXPECT_EQ(unique.size(), classes.size());
  for (const auto& c : classes) EXPECT_TRUE(vocabulary().count(c)) << c;
}

TEST_F(LibraryTest, WritesTheLpsbLayout) {
  const auto classes = generator_classes();
  EXPECT_EQ(result_->num_classes, static_cast<int>(classes.size()));
  EXPECT_GE(result_->models.size(), 100u);
  EXPECT_EQ(result_->models.size(), classes.size() * 18);
  std::set<int> ids;
  long long faces = 0;
  for (const auto& info : result_->models) {
    EXPECT_TRUE(ids.insert(info.id).second) << "duplicate id " << info.id;
    EXPECT_EQ(info.off_path, *dir_ / info.class_name / (std::to_string(info.id) + ".off"));
    EXPECT_EQ(info.labels_path, *dir_ / info.class_name / (std::to_string(info.id) + "_labels.txt"));
    EXPECT_TRUE(fs::is_regular_file(info.off_path));
    EXPECT_TRUE(fs::is_regular_file(info.labels_path));
    EXPECT_TRUE(fs::is_regular_file(*dir_ / info.class_name / (std::to_string(info.id) + "_seg") / "0.seg"));
    faces += info.num_faces;
  }
  EXPECT_EQ(faces, result_->total_faces);
  for (const auto& c : classes) {
    int n = 0;
    for (const auto& e : fs::directory_iterator(*dir_ / c)) n += e.path().extension() == ".off";
    EXPECT_EQ(n, 18) << c;
  }
}

TEST_F(LibraryTest, FilesParseBackWithEveryFaceLabeledOnce) {
  std::map<std::string, std::pair<int, int>> face_range;  // class -> (min, max) faces
  for (const auto& info : result_->models) {
    SCOPED_TRACE(info.off_path.string());
    Mesh m;
    std::string error;
    ASSERT_TRUE(parse_off(read_all(info.off_path), m, error)) << error;
    EXPECT_EQ(m.num_faces(), info.num_faces);
    EXPECT_EQ(m.num_vertices(), info.num_vertices);
    EXPECT_GE(m.num_faces(), 2000);
    EXPECT_LE(m.num_faces(), 20000);
    std::vector<std::string> labels;
    ASSERT_TRUE(parse_labels(read_all(info.labels_path), m.num_faces(), labels, error)) << error;
    std::set<std::string> distinct;
    for (size_t f = 0; f < labels.size(); ++f) {
      ASSERT_FALSE(labels[f].empty()) << "face " << f + 1 << " has no label";
      distinct.insert(labels[f]);
    }
    EXPECT_GE(distinct.size(), 3u);
    EXPECT_EQ(distinct.size(), info.labels.size());
    for (const auto& l : distinct) EXPECT_TRUE(vocabulary().at(info.class_name).count(l)) << l;
    // Segmentation file: one line per face, segments never straddle two labels.
    std::istringstream seg(read_all(info.off_path.parent_path() / (std::to_string(info.id) + "_seg") / "0.seg"));
    std::map<int, std::string> seg_label;
    int s, lines = 0;
    while (seg >> s) {
      ASSERT_LT(lines, m.num_faces());
      auto [it, inserted] = seg_label.emplace(s, labels[static_cast<size_t>(lines)]);
      EXPECT_EQ(it->second, labels[static_cast<size_t>(lines)]);
      ++lines;
    }
    EXPECT_EQ(lines, m.num_faces());
    EXPECT_GE(seg_label.size(), distinct.size());
    auto& r = face_range.try_emplace(info.class_name, 1 << 30, 0).first->second;
    r.first = std::min(r.first, m.num_faces());
    r.second = std::max(r.second, m.num_faces());
  }
  for (const auto& [c, r] : face_range) std::cout << "[ info ] " << c << ": " << r.first << ".." << r.second << " faces\n";
}

TEST_F(LibraryTest, FilesMatchGenerateModel) {
  for (size_t k : {size_t{0}, size_t{20}, result_->models.size() - 1}) {
    const auto& info = result_->models[k];
    std::vector<std::string> labels;
    const Mesh m = generate_model(info.class_name, static_cast<int>(k % 18), 2010, &labels);
    EXPECT_EQ(synth::off_text(m), read_all(info.off_path)) << info.off_path;
    EXPECT_EQ(synth::labels_text(labels), read_all(info.labels_path)) << info.labels_path;
  }
}

TEST_F(LibraryTest, RegenerationIsByteIdentical) {
  const fs::path other = temp_dir("again");
  const auto again = generate_library(other);
  ASSERT_EQ(again.models.size(), result_->models.size());
  int compared = 0;
  for (const auto& e : fs::recursive_directory_iterator(*dir_)) {
    if (!e.is_regular_file()) continue;
    const fs::path rel = fs::relative(e.path(), *dir_);
    ASSERT_TRUE(fs::exists(other / rel)) << rel;
    const std::string a = read_all(e.path()), b = read_all(other / rel);
    EXPECT_EQ(std::hash<std::string>{}(a), std::hash<std::string>{}(b)) << rel;
    EXPECT_EQ(a, b) << rel;
    ++compared;
  }
  EXPECT_EQ(compared, static_cast<int>(3 * result_->models.size()));
  fs::remove_all(other);
}

TEST(Generator, DifferentSeedsAndIndicesGiveDifferentModels) {
  const Mesh a = generate_model("Airplane", 0, 2010, nullptr);
  const Mesh b = generate_model("Airplane", 0, 2011, nullptr);
  const Mesh c = generate_model("Airplane", 1, 2010, nullptr);
  EXPECT_NE(synth::off_text(a), synth::off_text(b));
  EXPECT_NE(synth::off_text(a), synth::off_text(c));
  EXPECT_EQ(synth::off_text(a), synth::off_text(generate_model("Airplane", 0, 2010, nullptr)));
}

// Every part is a closed outward piece, the model is symmetric about x = 0, and part presence
// varies within a class (so removing a part and finding it elsewhere in the class makes sense).
TEST(Generator, ModelsAreClosedSymmetricAndVaried) {
  for (const auto& cls : generator_classes()) {
    SCOPED_TRACE(cls);
    std::map<std::string, int> models_with;  // label -> number of models carrying it
    std::set<int> face_counts;
    const int n = 18;
    for (int i = 0; i < n; ++i) {
      std::vector<std::string> labels;
      const Mesh m = generate_model(cls, i, 2010, &labels);
      ASSERT_EQ(labels.size(), static_cast<size_t>(m.num_faces()));
      ASSERT_EQ(m.face_node.size(), static_cast<size_t>(m.num_faces()));
      EXPECT_TRUE(m.V.allFinite());
      EXPECT_TRUE(synth::is_closed_oriented(m)) << cls << " " << i;
      // Per part: positive volume, one label.
      std::vector<double> vol(m.nodes.size(), 0.0);
      std::vector<std::string> node_label(m.nodes.size());
      for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
        const Eigen::Vector3d a = m.V.row(m.F(f, 0)).transpose().cast<double>();
        const Eigen::Vector3d b = m.V.row(m.F(f, 1)).transpose().cast<double>();
        const Eigen::Vector3d c = m.V.row(m.F(f, 2)).transpose().cast<double>();
        const int node = m.face_node[static_cast<size_t>(f)];
        vol[static_cast<size_t>(node)] += a.dot(b.cross(c)) / 6.0;
        auto& nl = node_label[static_cast<size_t>(node)];
        if (nl.empty()) nl = labels[static_cast<size_t>(f)];
        EXPECT_EQ(nl, labels[static_cast<size_t>(f)]);
      }
      for (size_t k = 0; k < vol.size(); ++k) EXPECT_GT(vol[k], 0.0) << m.nodes[k];
      // Mirror symmetry: bounding box and area-weighted centroid centred on x = 0.
      const float extent = (m.V.colwise().maxCoeff() - m.V.colwise().minCoeff()).maxCoeff();
      EXPECT_NEAR(m.V.col(0).maxCoeff(), -m.V.col(0).minCoeff(), 1e-4f * extent);
      double ax = 0.0, area = 0.0, min_area = 1e300, worst_shape = 0.0;
      for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
        const Vec3 a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
        const double w = 0.5 * (b - a).cross(c - a).norm();
        const double e = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
        ax += w * (a.x() + b.x() + c.x()) / 3.0;
        area += w;
        min_area = std::min(min_area, w);
        worst_shape = std::max(worst_shape, e * e / (2.0 * w));  // longest edge / its height
      }
      EXPECT_NEAR(ax / area, 0.0, 1e-4 * extent);
      // Non-degenerate, reasonably shaped triangles (worst measured: ~80, in spaceship noses).
      EXPECT_GT(min_area, 1e-5 * area / m.num_faces());
      EXPECT_LT(worst_shape, 150.0);
      std::set<std::string> distinct(labels.begin(), labels.end());
      for (const auto& l : distinct) ++models_with[l];
      face_counts.insert(m.num_faces());
    }
    EXPECT_GT(face_counts.size(), static_cast<size_t>(n / 2));  // proportions and counts vary
    const int optional = static_cast<int>(std::count_if(models_with.begin(), models_with.end(),
                                                        [n](const auto& kv) { return kv.second < n; }));
    EXPECT_GE(optional, 1) << "no optional part in " << cls;
  }
}

TEST(Generator, OptionalPartsAreSometimesPresentSometimesNot) {
  auto count = [](const std::string& cls, const std::string& label) {
    int with = 0;
    for (int i = 0; i < 18; ++i) {
      std::vector<std::string> labels;
      generate_model(cls, i, 2010, &labels);
      with += std::find(labels.begin(), labels.end(), label) != labels.end();
    }
    return with;
  };
  for (const auto& [cls, label] : std::vector<std::pair<std::string, std::string>>{
           {"Airplane", "engine"}, {"Chair", "arm"}, {"FourLeg", "tail"}, {"Lamp", "arm"}, {"Vehicle", "spoiler"}}) {
    const int with = count(cls, label);
    EXPECT_GT(with, 0) << cls << " " << label;
    EXPECT_LT(with, 18) << cls << " " << label;
  }
}

TEST(Generator, SubsetOfClassesKeepsIds) {
  const fs::path dir = temp_dir("subset");
  GenerateLibraryOptions o;
  o.models_per_class = 2;
  o.classes = {"Chair"};
  o.write_segmentations = false;
  const auto r = generate_library(dir, o);
  ASSERT_EQ(r.models.size(), 2u);
  EXPECT_EQ(r.num_classes, 1);
  const auto all = generator_classes();
  const int pos = static_cast<int>(std::find(all.begin(), all.end(), "Chair") - all.begin());
  EXPECT_EQ(r.models[0].id, pos * 2 + 1);
  EXPECT_TRUE(fs::is_regular_file(dir / "Chair" / (std::to_string(pos * 2 + 1) + ".off")));
  EXPECT_FALSE(fs::exists(dir / "Chair" / (std::to_string(pos * 2 + 1) + "_seg")));
  EXPECT_FALSE(fs::exists(dir / "Airplane"));
  fs::remove_all(dir);
}

TEST(Generator, BadInputThrowsInputError) {
  EXPECT_THROW(generate_model("Teapot", 0, 1, nullptr), InputError);
  EXPECT_THROW(generate_model("Chair", -1, 1, nullptr), InputError);
  const fs::path dir = temp_dir("bad");
  GenerateLibraryOptions o;
  o.models_per_class = 0;
  EXPECT_THROW(generate_library(dir, o), InputError);
  o.models_per_class = 1;
  o.classes = {"Chair", "Teapot"};
  EXPECT_THROW(generate_library(dir, o), InputError);
  // A file where the output folder should be.
  fs::create_directories(dir);
  std::ofstream(dir / "Chair") << "not a folder";
  o.classes = {"Chair"};
  EXPECT_THROW(generate_library(dir, o), InputError);
  fs::remove_all(dir);
}

TEST(OffWriter, FormatsMatchTheLpsbFiles) {
  const Mesh box = synth::make_box(Vec3(1, 1, 1), 1.0f);
  const std::string off = synth::off_text(box);
  EXPECT_EQ(off.rfind("OFF\n8 12 18\n", 0), 0u) << off.substr(0, 20);
  EXPECT_NE(off.find("-0.500000 -0.500000 -0.500000\n"), std::string::npos);
  EXPECT_NE(off.find("\n3 "), std::string::npos);
  EXPECT_EQ(std::count(off.begin(), off.end(), '\n'), 2 + 8 + 12);

  EXPECT_EQ(synth::labels_text({"body", "wing", "body", "wing", "tail"}), "body\n1 3 \nwing\n2 4 \ntail\n5 \n");
  EXPECT_THROW(synth::labels_text({"body", ""}), InputError);
  EXPECT_THROW(synth::labels_text({"two words"}), InputError);
  EXPECT_THROW(synth::write_off(fs::path("/nonexistent_dir_inspire/x.off"), box), InputError);
}

}  // namespace
}  // namespace inspire
