#include <gtest/gtest.h>

#include <string>

#include "sylva/core/text_format.hpp"

TEST(TextFormat, FormatsLikePrintfAndKeepsLongSentencesWhole) {
  EXPECT_EQ(sylva::format("%d points, %.2f m", 12, 0.456), "12 points, 0.46 m");
  EXPECT_EQ(sylva::format("%s", ""), "");
  const std::string long_word(1000, 'x');
  const std::string s = sylva::format("a %s b %d", long_word.c_str(), 7);
  EXPECT_EQ(s.size(), long_word.size() + 6);
  EXPECT_EQ(s.substr(0, 2), "a ");
  EXPECT_EQ(s.substr(s.size() - 4), " b 7");
}
