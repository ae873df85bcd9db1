#include "core/printable.h"

#include <gtest/gtest.h>

using namespace inspire;

TEST(Printable, ControlBytesAndBrokenUtf8BecomeQuestionMarks) {
  EXPECT_EQ(printable("plain text 123"), "plain text 123");
  EXPECT_EQ(printable("a\nb\rc\td\x1b[31me\x7f"), "a?b?c?d?[31me?");
  EXPECT_EQ(printable("caf\xc3\xa9 \xe2\x82\xac"), "caf\xc3\xa9 \xe2\x82\xac");  // valid UTF-8 kept
  EXPECT_EQ(printable("x\xff\xfey"), "x??y");
  EXPECT_EQ(printable("\xc3"), "?");              // cut sequence
  EXPECT_EQ(printable("\xc0\xaf"), "??");          // overlong
  EXPECT_EQ(printable("\xed\xa0\x80"), "???");     // surrogate
  EXPECT_EQ(printable("\xf4\x90\x80\x80"), "????");  // beyond U+10FFFF
}

TEST(Printable, LongTextIsCut) {
  const std::string s(100, 'a');
  EXPECT_EQ(printable(s, 10), std::string(10, 'a') + "...");
  EXPECT_EQ(quoted_piece(s, 4), "'aaaa...'");
  EXPECT_EQ(quoted_piece("ok"), "'ok'");
}

TEST(Printable, JsonTextNeverThrowsOnBadBytes) {
  const nlohmann::json j = {{"message", std::string("bad \xff\xfe bytes")}, {"n", 1}};
  std::string text;
  EXPECT_NO_THROW(text = json_text(j));
  EXPECT_TRUE(nlohmann::json::accept(text));
  EXPECT_NE(text.find("\xef\xbf\xbd"), std::string::npos);  // U+FFFD in place of the bad bytes
  EXPECT_EQ(nlohmann::json::parse(json_text(j, 2))["n"], 1);
}
