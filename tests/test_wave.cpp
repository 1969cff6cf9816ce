// test_wave.cpp: closed-form values of the incident wave shapes, presets, and the CSV loader's
// acceptance of a good file and its errors (with line numbers) on bad ones.
#include "solver/bars/wave.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <stdexcept>
#include <string>

namespace shpb::solver {
namespace {

constexpr double kTol = 1e-12;  // relative to the amplitude (values are O(1e8) Pa)

TEST(Wave, HalfSineClosedForm) {
  const Wave w = HalfSine{100e6, 50e-6};
  EXPECT_NEAR(stress_at(w, 25e-6), 100e6, kTol * 100e6);
  EXPECT_NEAR(stress_at(w, 10e-6), 100e6 * std::sin(std::numbers::pi * 0.2), kTol * 100e6);
  EXPECT_NEAR(stress_at(w, 0.0), 0.0, kTol * 100e6);
  EXPECT_EQ(stress_at(w, -1e-9), 0.0);
  EXPECT_EQ(stress_at(w, 50.001e-6), 0.0);
  EXPECT_DOUBLE_EQ(duration(w), 50e-6);
}

TEST(Wave, TrapezoidClosedForm) {
  const Wave w = Trapezoid{110e6, 100e-6, 60e-6, 40e-6};
  EXPECT_NEAR(stress_at(w, 25e-6), 110e6 * 0.25, kTol * 110e6);
  EXPECT_NEAR(stress_at(w, 100e-6), 110e6, kTol * 110e6);
  EXPECT_NEAR(stress_at(w, 130e-6), 110e6, kTol * 110e6);
  EXPECT_NEAR(stress_at(w, 170e-6), 110e6 * 0.75, kTol * 110e6);
  EXPECT_NEAR(stress_at(w, 200e-6), 0.0, kTol * 110e6);
  EXPECT_EQ(stress_at(w, -1e-6), 0.0);
  EXPECT_EQ(stress_at(w, 201e-6), 0.0);
  EXPECT_DOUBLE_EQ(duration(w), 200e-6);
}

TEST(Wave, MeasuredInterpolatesLinearlyAndIsZeroOutside) {
  const Wave w = Measured{{10e-6, 20e-6, 40e-6}, {0.0, 50e6, 10e6}};
  EXPECT_NEAR(stress_at(w, 15e-6), 25e6, kTol * 50e6);
  EXPECT_NEAR(stress_at(w, 20e-6), 50e6, kTol * 50e6);
  EXPECT_NEAR(stress_at(w, 30e-6), 30e6, kTol * 50e6);
  EXPECT_NEAR(stress_at(w, 40e-6), 10e6, kTol * 50e6);
  EXPECT_EQ(stress_at(w, 5e-6), 0.0);
  EXPECT_EQ(stress_at(w, 41e-6), 0.0);
  EXPECT_DOUBLE_EQ(duration(w), 40e-6);
}

TEST(Wave, ValidateRejectsMalformedWaves) {
  EXPECT_THROW(validate(HalfSine{1e6, 0.0}), std::invalid_argument);
  EXPECT_THROW(validate(Trapezoid{1e6, -1e-6, 0.0, 1e-6}), std::invalid_argument);
  EXPECT_THROW(validate(Trapezoid{NAN, 1e-6, 0.0, 1e-6}), std::invalid_argument);
  EXPECT_THROW(validate(Measured{{0.0, 0.0}, {1.0, 2.0}}), std::invalid_argument);
  EXPECT_THROW(validate(Measured{{0.0}, {1.0}}), std::invalid_argument);
  EXPECT_NO_THROW(validate(HalfSine{1e6, 1e-6}));
}

TEST(Wave, PresetsAreTheTableAndSeparateAtTheGauge) {
  // Table 5: the incident gauge is 930 mm from the specimen; c = 4970 m/s (Table 3).
  const double limit = max_separable_duration(0.930, 4970.0);
  EXPECT_NEAR(limit, 374.245e-6, 1e-9);
  ASSERT_EQ(preset_names().size(), 3u);
  for (const std::string& name : preset_names()) {
    const Wave w = preset_wave(name);
    EXPECT_NO_THROW(validate(w)) << name;
    EXPECT_LT(duration(w), limit) << name;
  }
  const auto w2 = std::get<Trapezoid>(preset_wave("wave2"));
  EXPECT_DOUBLE_EQ(w2.amplitude_Pa, 298e6);
  EXPECT_DOUBLE_EQ(w2.rise_s, 100e-6);
  try {
    (void)preset_wave("wave9");
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("wave9"), std::string::npos) << what;
    EXPECT_NE(what.find("wave1, wave2, wave3"), std::string::npos) << what;
  }
}

class WaveCsv : public ::testing::Test {
 protected:
  std::filesystem::path dir_ = std::filesystem::temp_directory_path() /
                               ("shpb_test_wave_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
                                "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
  void SetUp() override { std::filesystem::create_directories(dir_); }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string write(const std::string& text) {
    const auto path = dir_ / "wave.csv";
    std::ofstream(path) << text;
    return path.string();
  }
  // Loading `text` must fail with an error that names the file, `line_tag` and `fragment`.
  void expect_error(const std::string& text, const std::string& line_tag, const std::string& fragment) {
    const std::string path = write(text);
    try {
      (void)load_wave_csv(path);
      FAIL() << "no throw for:\n" << text;
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(path + ": line " + line_tag + ":"), std::string::npos) << what;
      EXPECT_NE(what.find(fragment), std::string::npos) << what;
    }
  }
};

TEST_F(WaveCsv, ParsesHeaderCommentsAndConvertsUnits) {
  const std::string path = write("# measured pulse\ntime_us,stress_MPa\n0,0\n# mid comment\n10, 50.5\n\n20,-1e1\n");
  const Measured m = load_wave_csv(path);
  ASSERT_EQ(m.times_s.size(), 3u);
  EXPECT_NEAR(m.times_s[1], 10e-6, 1e-18);
  EXPECT_NEAR(m.stresses_Pa[1], 50.5e6, 1e-6);
  EXPECT_NEAR(m.stresses_Pa[2], -10e6, 1e-6);
  EXPECT_NEAR(stress_at(Wave{m}, 5e-6), 25.25e6, 1e-12 * 50.5e6);
}

TEST_F(WaveCsv, NoHeaderMeansMicrosecondsAndMegapascals) {
  const Measured m = load_wave_csv(write("0,0\r\n100,2\r\n"));
  ASSERT_EQ(m.times_s.size(), 2u);
  EXPECT_NEAR(m.times_s[1], 100e-6, 1e-18);
  EXPECT_NEAR(m.stresses_Pa[1], 2e6, 1e-9);
}

TEST_F(WaveCsv, NonNumericField) {
  expect_error("time_us,stress_MPa\n0,0\n1,abc\n", "3", "column stress_MPa: not a number");
}
TEST_F(WaveCsv, WrongHeaderIsNonNumeric) {
  expect_error("time_s,stress_Pa\n0,0\n", "1", "column time_us: not a number");
}
TEST_F(WaveCsv, WrongColumnCount) { expect_error("0,0\n1,2,3\n", "2", "2 columns"); }
TEST_F(WaveCsv, SingleColumn) { expect_error("# c\n0,0\n5\n", "3", "2 columns"); }
TEST_F(WaveCsv, NonIncreasingTime) { expect_error("0,0\n2,1\n2,3\n", "3", "not later than the time on line 2"); }
TEST_F(WaveCsv, NonFiniteValue) { expect_error("0,0\n1,nan\n", "2", "not a finite number"); }
TEST_F(WaveCsv, InfiniteTime) { expect_error("0,0\ninf,1\n", "2", "not a finite number"); }
TEST_F(WaveCsv, FewerThanTwoRows) { expect_error("time_us,stress_MPa\n0,1\n", "2", "at least 2"); }

TEST_F(WaveCsv, MissingFile) {
  const std::string path = (dir_ / "absent.csv").string();
  try {
    (void)load_wave_csv(path);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path), std::string::npos) << what;
    EXPECT_NE(what.find("cannot open"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace shpb::solver
