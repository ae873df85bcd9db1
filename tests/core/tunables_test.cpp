#include "core/tunables.h"

#include <gtest/gtest.h>

#include "core/error.h"

using namespace inspire;

namespace {

struct Options {
  float weight = 0.5f;
  int count = 3;
  bool on = true;
  std::uint64_t seed = 1;
  std::int64_t pairs = 0;
};

Tunables bound(Options& o) {
  Tunables t;
  t.add("nested.weight", &o.weight, "a weight");
  t.add("count", &o.count, "a count");
  t.add("on", &o.on, "a switch");
  t.add("seed", &o.seed, "a seed");
  t.add("pairs", &o.pairs, "pairs");
  return t;
}

}  // namespace

TEST(Tunables, SetsEachTypeAndTheLastAssignmentWins) {
  Options o;
  Tunables t = bound(o);
  t.set_all({"nested.weight=0.25", "count=7", "on=false", "seed=42", "pairs=-5", "count=9"});
  EXPECT_FLOAT_EQ(o.weight, 0.25f);
  EXPECT_EQ(o.count, 9);
  EXPECT_FALSE(o.on);
  EXPECT_EQ(o.seed, 42u);
  EXPECT_EQ(o.pairs, -5);
  t.set("on=1");
  EXPECT_TRUE(o.on);
  EXPECT_EQ(t.entries()[1].value(), "9");
}

TEST(Tunables, RefusesUnknownKeysAndBadValuesWithoutChangingAnything) {
  Options o;
  Tunables t = bound(o);
  for (const char* bad : {"weight=1", "nested.weight=abc", "nested.weight=1.5x", "nested.weight=inf", "count=2.5",
                          "count=99999999999", "on=maybe", "seed=-1", "=3", "count=", "count"}) {
    EXPECT_THROW(t.set(bad), InputError) << bad;
  }
  EXPECT_FLOAT_EQ(o.weight, 0.5f);
  EXPECT_EQ(o.count, 3);
  try {
    t.set("weight=1");
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("nested.weight"), std::string::npos) << e.what();  // the near name
  }
  EXPECT_THROW(t.add("count", &o.count, "again"), std::invalid_argument);
}

TEST(Tunables, HelpListsEveryKeyWithItsValue) {
  Options o;
  const std::string help = bound(o).help();
  for (const char* line : {"nested.weight (0.5): a weight", "count (3): a count", "on (true): a switch", "seed (1)"})
    EXPECT_NE(help.find(line), std::string::npos) << line;
}
