// GET /api/libraries/{lib}/suggestions/{id}/preview.png: a PNG of the segment on its model
// (the Blender add-on's card pictures), behind the token, with JSON errors.
#include "server/card_preview.h"

#include <gtest/gtest.h>

#include "render/png_writer.h"
#include "server_fixture.h"

using namespace inspire;
using namespace inspire::test;

TEST(CardPreview, PngOfTheSegmentInRedOnItsModelBehindTheToken) {
  TestServer t;
  auto r = t.client->Get("/api/libraries/testlib/suggestions/1.0/preview.png?size=96");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "image/png");
  const fs::path png = fs::temp_directory_path() / ("card-preview-" + std::to_string(::getpid()) + ".png");
  std::ofstream(png, std::ios::binary) << r->body;
  const Image img = read_png(png);
  fs::remove(png);
  ASSERT_EQ(img.width, 96);
  ASSERT_EQ(img.height, 96);
  int red = 0, other = 0;  // the segment in red, the rest of the model faint grey on white
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const std::uint8_t* p = img.pixel(x, y);
      if (p[0] > 120 && p[0] > 2 * p[1] && p[0] > 2 * p[2]) ++red;
      else if (p[0] < 250) ++other;
    }
  EXPECT_GT(red, 20);
  EXPECT_GT(other, 20);
  // The same picture again comes from the cache, byte for byte.
  EXPECT_EQ(t.client->Get("/api/libraries/testlib/suggestions/1.0/preview.png?size=96")->body, r->body);

  auto json_status = [&](const char* path) {
    auto a = t.client->Get(path);
    EXPECT_TRUE(a && !nlohmann::json::parse(a->body, nullptr, false).is_discarded()) << path;
    return a ? a->status : -1;
  };
  EXPECT_EQ(json_status("/api/libraries/nolib/suggestions/1.0/preview.png"), 404);
  EXPECT_EQ(json_status("/api/libraries/testlib/suggestions/999.0/preview.png"), 404);
  EXPECT_EQ(json_status("/api/libraries/testlib/suggestions/1.999/preview.png"), 404);
  EXPECT_EQ(json_status("/api/libraries/testlib/suggestions/1.0/preview.png?size=8"), 400);
  EXPECT_EQ(json_status("/api/libraries/testlib/suggestions/1.0/preview.png?size=abc"), 400);
  EXPECT_EQ(t.anonymous()->Get("/api/libraries/testlib/suggestions/1.0/preview.png")->status, 401);
}
