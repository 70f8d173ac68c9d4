// Tests of the GENEA transcript reader (data/tsv.h): word splitting, tolerated layouts, errors.
#include <gtest/gtest.h>

#include "core/util/error.h"
#include "core/util/fs.h"
#include "data/tsv.h"
#include "tests/test_util.h"

namespace llanim::data {
namespace {

using testing::ScratchDir;

// The message of the Error that parse_transcript throws on `text`, or "" if none.
std::string error_of(const std::string& text) {
  try {
    parse_transcript(text, "x.tsv");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Tsv, ReadsOneWordPerEntry) {
  const auto w = parse_transcript("0.5\t0.9\thello\n1.0\t1.25\tworld\n", "x.tsv");
  ASSERT_EQ(w.size(), 2u);
  EXPECT_DOUBLE_EQ(w[0].start, 0.5);
  EXPECT_DOUBLE_EQ(w[0].end, 0.9);
  EXPECT_EQ(w[0].text, "hello");
  EXPECT_DOUBLE_EQ(w[1].start, 1.0);
  EXPECT_DOUBLE_EQ(w[1].end, 1.25);
  EXPECT_EQ(w[1].text, "world");
}

TEST(Tsv, SplitsMultiWordEntriesEvenly) {
  const auto w = parse_transcript("1.0\t2.5\tI was  thinking\n3\t3\t### ok\n", "x.tsv");
  ASSERT_EQ(w.size(), 5u);
  EXPECT_EQ(w[0].text, "I");
  EXPECT_EQ(w[1].text, "was");
  EXPECT_EQ(w[2].text, "thinking");
  EXPECT_DOUBLE_EQ(w[0].start, 1.0);
  EXPECT_DOUBLE_EQ(w[0].end, 1.5);
  EXPECT_DOUBLE_EQ(w[1].start, 1.5);
  EXPECT_DOUBLE_EQ(w[1].end, 2.0);
  EXPECT_DOUBLE_EQ(w[2].start, 2.0);
  EXPECT_DOUBLE_EQ(w[2].end, 2.5);
  // A zero-length entry gives zero-length words.
  EXPECT_EQ(w[3].text, "###");
  EXPECT_DOUBLE_EQ(w[3].start, 3.0);
  EXPECT_DOUBLE_EQ(w[4].end, 3.0);
}

TEST(Tsv, LastSplitWordEndsExactlyAtEntryEnd) {
  // 0.1 / 3 is not exact in binary: the last word must still end at the entry's end.
  const auto w = parse_transcript("0\t0.1\ta b c\n", "x.tsv");
  ASSERT_EQ(w.size(), 3u);
  EXPECT_EQ(w[2].end, 0.1);
  EXPECT_EQ(w[1].end, w[2].start);
}

TEST(Tsv, EmptyFileGivesNoWords) {
  ScratchDir dir;
  fs_util::write_file_atomic(dir / "empty.tsv", "");
  EXPECT_TRUE(read_transcript(dir / "empty.tsv").empty());
  EXPECT_TRUE(parse_transcript("\n\r\n  \n", "x.tsv").empty());
}

TEST(Tsv, ToleratesCrlfAndTrailingBlankLines) {
  const auto w = parse_transcript("0\t1\tyes\r\n1\t2\tno\r\n\r\n\n", "x.tsv");
  ASSERT_EQ(w.size(), 2u);
  EXPECT_EQ(w[0].text, "yes");
  EXPECT_EQ(w[1].text, "no");
  EXPECT_DOUBLE_EQ(w[1].end, 2.0);
}

TEST(Tsv, OverlappingEntriesAreAccepted) {
  const auto w = parse_transcript("0\t1.2\tone\n1.0\t2\ttwo\n1.0\t1.5\tthree\n", "x.tsv");
  ASSERT_EQ(w.size(), 3u);
}

TEST(Tsv, WrongColumnCountIsAnErrorNamingTheLine) {
  EXPECT_EQ(error_of("0\t1\thi\n0.5\t1\n"), "x.tsv:2: expected 3 tab-separated columns (start, end, text), got 2");
  EXPECT_NE(error_of("0\t1\thi\tthere\n").find("x.tsv:1: expected 3"), std::string::npos);
  // Spaces are not column separators.
  EXPECT_NE(error_of("0 1 hi\n").find("x.tsv:1: expected 3"), std::string::npos);
}

TEST(Tsv, NonNumericTimeIsAnError) {
  EXPECT_EQ(error_of("0\t1\ta\nabc\t2\tb\n"), "x.tsv:2: start time 'abc' is not a number");
  EXPECT_EQ(error_of("0\t1.5s\ta\n"), "x.tsv:1: end time '1.5s' is not a number");
  EXPECT_EQ(error_of("\t1\ta\n"), "x.tsv:1: start time is empty");
}

TEST(Tsv, NanAndInfinityAreErrors) {
  EXPECT_EQ(error_of("nan\t1\ta\n"), "x.tsv:1: start time 'nan' is not a finite number");
  EXPECT_EQ(error_of("0\tinf\ta\n"), "x.tsv:1: end time 'inf' is not a finite number");
  EXPECT_EQ(error_of("0\t1e999\ta\n"), "x.tsv:1: end time '1e999' is not a finite number");
}

TEST(Tsv, NegativeTimeIsAnError) {
  EXPECT_EQ(error_of("-0.5\t1\ta\n"), "x.tsv:1: start time -0.5 is negative");
}

TEST(Tsv, TextThatIsNotUtf8IsAnError) {
  // Latin-1 "caf\xe9": the text cache's words.json could not be written (after other files were).
  EXPECT_EQ(error_of("0\t1\tcaf\xe9\n"), "x.tsv:1: text is not valid UTF-8 (byte 4 of the text column)");
  EXPECT_EQ(error_of("0\t1\tok\n1\t2\t\xe2\x82\n"), "x.tsv:2: text is not valid UTF-8 (byte 1 of the text column)");
  EXPECT_EQ(error_of("0\t1\t\xc0\xaf\n"), "x.tsv:1: text is not valid UTF-8 (byte 1 of the text column)");  // overlong '/'
  EXPECT_EQ(parse_transcript("0\t1\tcaf\xc3\xa9 \xe2\x82\xac\n", "x.tsv").size(), 2u);
}

TEST(Tsv, StartAfterEndIsAnError) {
  EXPECT_EQ(error_of("0\t1\ta\n2.5\t2.0\tb\n"), "x.tsv:2: start 2.5 is after end 2.0");
}

TEST(Tsv, UnsortedEntriesAreAnErrorNamingBothLines) {
  EXPECT_EQ(error_of("0\t1\ta\n2\t3\tb\n\n1\t1.5\tc\n"),
            "x.tsv:4: entry starts at 1 s, before the entry on line 2: transcript is not in time order");
}

TEST(Tsv, EmptyTextIsAnError) {
  EXPECT_EQ(error_of("0\t1\t  \n"), "x.tsv:1: text column is empty");
}

TEST(Tsv, ErrorsNameTheFilePath) {
  ScratchDir dir;
  const auto path = dir / "bad.tsv";
  fs_util::write_file_atomic(path, "0\t1\tok\nx\t1\tbad\n");
  try {
    read_transcript(path);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), path.string() + ":2: start time 'x' is not a number");
  }
  EXPECT_THROW(read_transcript(dir / "missing.tsv"), Error);
}

}  // namespace
}  // namespace llanim::data
