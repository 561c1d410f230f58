// The private helpers every library folder shares (src/util/): the one seeded random stream
// behind "same seed, same result", hashing, file reading and its errors, and the text encoders.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>

#include "musel/error.hpp"
#include "support/fixtures.hpp"
#include "util/files.hpp"
#include "util/hash.hpp"
#include "util/parallel.hpp"
#include "util/random.hpp"
#include "util/text.hpp"

namespace {

using namespace musel;
using namespace musel::detail;

TEST(UtilRandom, Uniform01IsTheTop53BitsOfOneDraw) {
  // The first output of std::mt19937_64 with its default seed is 14514284786278117030 (the
  // standard fixes the engine): its top 53 bits are 7087053118299861, divided by 2^53.
  std::mt19937_64 g;
  EXPECT_EQ(uniform01(g), 7087053118299861.0 / 9007199254740992.0);
  std::mt19937_64 h;
  h.discard(1);
  EXPECT_EQ(uniform01(g), static_cast<double>(h() >> 11) * 0x1.0p-53);  // one draw per value
}

TEST(UtilRandom, ExponentialOfRateZeroNeverFiresAndDrawsOnlyWhenAskedTo) {
  std::mt19937_64 a, b, fresh;
  EXPECT_EQ(exponential(a, 0.0), std::numeric_limits<double>::infinity());
  EXPECT_EQ(a(), fresh());  // nothing drawn
  EXPECT_EQ(exponential_always_drawn(b, 0.0), std::numeric_limits<double>::infinity());
  std::mt19937_64 second;
  second.discard(1);
  EXPECT_EQ(b(), second());  // one draw, so the stream stays aligned
}

TEST(UtilRandom, ExponentialIsTheInverseOfItsDistribution) {
  std::mt19937_64 g(7), h(7);
  const double u = uniform01(h);
  EXPECT_DOUBLE_EQ(exponential(g, 2.0), -std::log1p(-u) / 2.0);
}

TEST(UtilRandom, GammaHasItsMeanAndVariance) {
  // mean 8, shape 4: variance mean^2/shape = 16; over 40000 draws the sample mean is within
  // 4 standard errors (0.08) and the variance within 5 %. Seeded: the same numbers every run.
  for (const double shape : {0.5, 4.0}) {
    std::mt19937_64 g(2004);
    const int n = 40000;
    double sum = 0.0, sum2 = 0.0;
    for (int i = 0; i < n; ++i) {
      const double x = gamma(g, 8.0, shape);
      ASSERT_GT(x, 0.0);
      sum += x;
      sum2 += x * x;
    }
    const double mean = sum / n, var = sum2 / n - mean * mean;
    const double sd = 8.0 / std::sqrt(shape);
    EXPECT_NEAR(mean, 8.0, 4 * sd / std::sqrt(n)) << "shape " << shape;
    EXPECT_NEAR(var / (sd * sd), 1.0, shape < 1 ? 0.1 : 0.05) << "shape " << shape;
  }
}

TEST(UtilHash, KnownValues) {
  EXPECT_EQ(splitmix64(0), 0xe220a8397b1dcdafULL);  // splitmix64's first output from seed 0
  EXPECT_EQ(fmix64(0), 0u);
  EXPECT_EQ(fmix64(1), 0xb456bcfc34c2cb2cULL);
}

TEST(UtilFiles, ReadFileGivesTheBytesOrALocatedError) {
  const auto dir = fixtures::scratch_dir();
  const auto file = dir / "a.txt";
  std::ofstream(file, std::ios::binary) << "one\ntwo\0three";
  EXPECT_EQ(read_file(file, "the file"), std::string("one\ntwo"));
  auto message = [](const std::filesystem::path& p) {
    try {
      read_file(p, "the trace file");
    } catch (const parse_error& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  EXPECT_EQ(
      message(dir / "missing.txt"),
      (dir / "missing.txt").string() + ": cannot open the trace file: No such file or directory");
  EXPECT_EQ(message(dir), dir.string() + ": is a folder, not the trace file");
}

TEST(UtilFiles, DevicesAreRefusedUnreadAndTheSizeLimitHolds) {
  const auto dir = fixtures::scratch_dir();
  auto message = [](const std::filesystem::path& p) {
    try {
      read_file(p, "the model file");
    } catch (const parse_error& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  const auto zero = dir / "zero.yaml";
  std::filesystem::remove(zero);
  std::filesystem::create_symlink("/dev/zero", zero);
  EXPECT_EQ(message(zero), zero.string() +
                               ": is a character device, not the model file (musel reads "
                               "regular files and pipes)");
  const auto big = dir / "big.txt";
  std::ofstream(big, std::ios::binary) << std::string(2000, 'x');
  const std::uint64_t before = max_input_size();
  set_max_input_size(1000);
  EXPECT_EQ(message(big), big.string() +
                              ": the model file is larger than the input limit of 1000 bytes "
                              "(--max-input-size)");
  set_max_input_size(before);
  EXPECT_EQ(read_file(big, "the file").size(), 2000u);
}

TEST(UtilText, PrintableEscapesTerminalControlsEverywhereATableShowsThem) {
  EXPECT_EQ(printable("go\x1b[31mred"), "go\\x1b[31mred");
  EXPECT_EQ(printable("bell\a, del\x7f, c1 \xc2\x9b"), "bell\\x07, del\\x7f, c1 \\x9b");
  EXPECT_EQ(printable("caf\xc3\xa9 |q|"), "caf\xc3\xa9 |q|");  // UTF-8 and | kept
  EXPECT_EQ(text_table({"state"}, {{"idle\x1b[2J"}}), "state\nidle\\x1b[2J\n");
}

TEST(UtilText, CsvFieldQuotesOnlyWhatAReaderWouldMisread) {
  EXPECT_EQ(csv_field("idle"), "idle");
  EXPECT_EQ(csv_field("idle|empty"), "idle|empty");
  EXPECT_EQ(csv_field("a,b"), "\"a,b\"");
  EXPECT_EQ(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
  EXPECT_EQ(csv_field(""), "\"\"");
  EXPECT_EQ(csv_field("#tag"), "\"#tag\"");
  EXPECT_EQ(csv_field(" x"), "\" x\"");
  EXPECT_EQ(csv_field("two\nlines"), "\"two\nlines\"");
}

TEST(UtilText, TextTableAlignsByDisplayWidth) {
  const std::string t =
      text_table({"k", "μ(initial)", "x"}, {{"μ^0", "1.8528", "a"}, {"μ^10", "4.1663", ""}});
  EXPECT_EQ(t,
            "k     μ(initial)  x\n"
            "μ^0       1.8528  a\n"
            "μ^10      4.1663\n");
  EXPECT_EQ(text_table({"item", "value"}, {{"a", "long text"}}, true),
            "item  value\n"
            "a     long text\n");
  EXPECT_EQ(display_width("μ(initial)"), 10u);
}

TEST(UtilText, MarkdownTableEscapesPipes) {
  EXPECT_EQ(md_table({"state", "μ"}, {{"idle|empty", "0.5"}}),
            "| state | μ |\n| --- | ---: |\n| idle\\|empty | 0.5 |\n");
  EXPECT_EQ(md_table({"a", "b"}, {}, false), "| a | b |\n| --- | --- |\n");
}

TEST(UtilText, GnuplotQuoting) {
  EXPECT_EQ(gnuplot_double_quoted("S* \"best\" \\ end"), "\"S* \\\"best\\\" \\\\ end\"");
  EXPECT_EQ(gnuplot_single_quoted("it's"), "'it''s'");
}

TEST(UtilParallel, EveryTaskRunsAndTheFirstErrorByOrderIsRethrown) {
  for (const std::size_t threads : {1u, 2u}) {
    int a = 0, b = 0;
    run_parallel({[&] { a = 1; }, [&] { b = 2; }}, threads);
    EXPECT_EQ(a + b, 3);
    try {
      run_parallel({[&] { a = 5; }, [] { throw std::runtime_error("second"); },
                    [] { throw std::runtime_error("third"); }},
                   threads);
      FAIL() << "no exception";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "second");
    }
    EXPECT_EQ(a, 5);  // the other tasks still ran
  }
}

}  // namespace
