// Figures: each run figure is written from a run.h5 alone (synthetic files with known signals,
// tests/synthetic_run_h5.hpp) and has its axes, series and marked numbers (read back from the SVG); the
// study's DIF figure has one series per (wave, beta') group, the Table 7 overlay when the study is the
// paper's and the literature curves on request; the literature formulas meet their published values;
// hostile strings in scenes, study names and labels cannot run gnuplot commands.
#include <gtest/gtest.h>

#include <cstdlib>
#include <regex>

#include "runner/figures/dif_figure.hpp"
#include "runner/figures/literature_dif.hpp"
#include "runner/figures/run_figures.hpp"
#include "tests/service_test_util.hpp"
#include "tests/synthetic_run_h5.hpp"

using namespace shpb::testing;
namespace figs = shpb::runner::figures;
using nlohmann::json;

namespace {

std::string unescape(std::string s) {
  const std::pair<const char*, const char*> entities[] = {{"&lt;", "<"}, {"&gt;", ">"}, {"&quot;", "\""}, {"&apos;", "'"}, {"&amp;", "&"}};
  for (const auto& [e, c] : entities)
    for (size_t p; (p = s.find(e)) != std::string::npos;) s.replace(p, std::string(e).size(), c);
  return s;
}

// What a gnuplot SVG shows: its text elements (axis labels, tick labels, key entries, labels) and the
// titles of its plot groups (one per series).
struct Svg {
  std::vector<std::string> texts, series;
  explicit Svg(const std::string& svg) {
    static const std::regex text_re("<text[^>]*>([\\s\\S]*?)</text>"), tag_re("<[^>]+>"),
        series_re("<g id=\"gnuplot_plot_[0-9]+[a-z]?\" ><title>([\\s\\S]*?)</title>");
    for (std::sregex_iterator it(svg.begin(), svg.end(), text_re), end; it != end; ++it)
      texts.push_back(unescape(std::regex_replace((*it)[1].str(), tag_re, "")));
    for (std::sregex_iterator it(svg.begin(), svg.end(), series_re), end; it != end; ++it)
      series.push_back(unescape((*it)[1].str()));
  }
  bool has_text(const std::string& t) const { return std::find(texts.begin(), texts.end(), t) != texts.end(); }
  bool has_series(const std::string& t) const { return std::find(series.begin(), series.end(), t) != series.end(); }
  // The first text starting with `prefix`, "" when none.
  std::string text_starting(const std::string& prefix) const {
    for (const auto& t : texts)
      if (t.rfind(prefix, 0) == 0) return t;
    for (const auto& t : series)
      if (t.rfind(prefix, 0) == 0) return t;
    return "";
  }
};

double number_after(const std::string& text, const std::string& marker) {
  const size_t p = text.find(marker);
  if (p == std::string::npos) return NAN;
  return std::strtod(text.c_str() + p + marker.size(), nullptr);
}

std::map<std::string, Svg> render_all(const fs::path& h5, const fs::path& out) {
  std::map<std::string, Svg> svgs;
  for (const auto& path : figs::write_run_figures(figs::read_run(h5), figs::Format::svg, out))
    svgs.emplace(path.stem().string(), Svg(slurp(path)));
  return svgs;
}

shpb::runner::TableRow dif_row(const std::string& type, const json& wave, double bn, double bs, double dyn, double rate2) {
  shpb::runner::TableRow r;
  r.state = "done";
  r.labels = {{"type", type}, {"wave", wave}, {"beta_n", bn}, {"beta_s", bs}, {"seed", 1}};
  r.dynamic_strength_MPa = dyn;
  r.static_strength_MPa = 10.0;
  r.strain_rate_1 = rate2 / 2, r.strain_rate_2 = rate2, r.strain_rate_3 = rate2 * 1.486;
  r.equilibrium_ok = true;
  return r;
}

}  // namespace

TEST(RunFigures, BrazilianRunGivesGaugesFacesStressAndCrackMapWithTheirAxesAndNumbers) {
  TempDir d;
  write_synthetic_run_h5(d.path / "run.h5", {"shpb_brazilian", {{"wave", {{"preset", "wave2"}}}}, {}, 40, 30.0});
  const auto svgs = render_all(d.path, d.path / "figures");
  ASSERT_EQ(svgs.size(), 4u);  // no side view (compression only), no stress-strain (static only)
  for (const char* name : {"gauges", "faces", "stress", "cracks_face"}) ASSERT_TRUE(svgs.count(name)) << name;

  const Svg& g = svgs.at("gauges");
  EXPECT_TRUE(g.has_text("time [us]"));
  EXPECT_TRUE(g.has_text("strain [1e-6] (tension > 0)"));
  EXPECT_TRUE(g.has_series("incident bar gauge (930 mm from face a)"));
  EXPECT_TRUE(g.has_series("transmission bar gauge (605 mm from face b)"));
  for (const char* w : {"incident", "reflected", "transmitted"}) EXPECT_TRUE(g.has_text(w)) << w;

  const Svg& f = svgs.at("faces");
  for (const char* s : {"incident wave", "reflected wave", "transmitted wave", "F_a (incident face)", "F_b (transmission face)"})
    EXPECT_TRUE(f.has_series(s)) << s;
  EXPECT_TRUE(f.has_text("face force [kN]"));
  EXPECT_TRUE(f.has_text("strain [1e-6]"));
  EXPECT_TRUE(f.has_text("equilibrium window: error 0.080 (passes 0.15)")) << ::testing::PrintToString(f.texts);

  const Svg& s = svgs.at("stress");
  EXPECT_TRUE(s.has_text("tensile stress 2P/(pi D t) [MPa]"));
  EXPECT_TRUE(s.has_series("specimen stress"));
  EXPECT_TRUE(s.has_series("peak: 30 MPa at 450 us"));
  EXPECT_TRUE(s.has_text("tau' = 49 us")) << ::testing::PrintToString(s.texts);
  // Stress rises linearly by 30 MPa over 400-450 us: the refitted slope over 415-435 us is 600 GPa/s.
  const std::string fit = s.text_starting("fit over 415-435 us: ");
  ASSERT_FALSE(fit.empty());
  EXPECT_NEAR(number_after(fit, ": "), 600.0, 0.5);

  const Svg& c = svgs.at("cracks_face");
  EXPECT_TRUE(c.has_series("tension"));
  EXPECT_TRUE(c.has_series("shear"));
  EXPECT_TRUE(c.has_text("by mode: 36 tension, 4 shear"));
  EXPECT_TRUE(c.has_text("break time [us]"));
  EXPECT_TRUE(c.has_text("x, along the bars [mm]"));
}

TEST(RunFigures, CompressionRunAlsoGetsTheCylinderSideAndStaticRunItsStressStrainCurve) {
  TempDir d;
  write_synthetic_run_h5(d.path / "c.h5", {"shpb_compression", json::object(), {}, 20, 120.0});
  const auto c = render_all(d.path / "c.h5", d.path / "c");
  ASSERT_TRUE(c.count("cracks_side"));
  EXPECT_TRUE(c.at("cracks_side").has_text("x, along the bars [mm]"));
  EXPECT_TRUE(c.at("cracks_face").has_text("z [mm]"));
  EXPECT_TRUE(c.at("stress").has_text("axial stress F_b/A_s [MPa]"));
  EXPECT_TRUE(c.at("stress").text_starting("tau'").empty());  // tau' and the fit are Brazilian-only

  write_synthetic_run_h5(d.path / "s.h5", {"static_ucs", json::object(), {}, 10, 30.0});
  const auto s = render_all(d.path / "s.h5", d.path / "s");
  ASSERT_TRUE(s.count("stress_strain"));
  EXPECT_FALSE(s.count("gauges"));
  const Svg& curve = s.at("stress_strain");
  EXPECT_TRUE(curve.has_series("axial strain"));
  EXPECT_TRUE(curve.has_series("lateral strain"));
  EXPECT_TRUE(curve.has_text("40-60 % of the peak: E = 10 GPa, nu = 0.2"));
  EXPECT_NEAR(number_after(curve.text_starting("axial fit: "), "axial fit: "), 10.0, 0.01);  // 30 MPa at 3e-3
}

TEST(RunFigures, EveryFormatIsWrittenAndABadFileIsRefusedByName) {
  TempDir d;
  write_synthetic_run_h5(d.path / "run.h5", {});
  const figs::RunData run = figs::read_run(d.path / "run.h5");
  const std::string pdf = figs::render_run_figure(*figs::find_run_figure("stress"), run, figs::Format::pdf);
  const std::string png = figs::render_run_figure(*figs::find_run_figure("stress"), run, figs::Format::png);
  EXPECT_EQ(pdf.substr(0, 5), "%PDF-");
  EXPECT_EQ(png.substr(1, 3), "PNG");
  EXPECT_THROW(figs::parse_format("jpg"), std::invalid_argument);
  write_text(d.path / "bad.h5", "token 3\n");
  try {
    figs::read_run(d.path / "bad.h5");
    FAIL() << "a text file was read as run.h5";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.h5 is not an HDF5 file"), std::string::npos) << e.what();
  }
}

TEST(RunFigures, AnotherLayoutVersionIsRefusedNamingTheFileAndBothVersions) {
  TempDir d;
  SyntheticRun later;
  later.layout_version = 2.0;
  write_synthetic_run_h5(d.path / "later.h5", later);
  SyntheticRun none;
  none.layout_version.reset();
  write_synthetic_run_h5(d.path / "none.h5", none);
  for (const auto& [name, found] : {std::pair<std::string, std::string>{"later.h5", "2"}, {"none.h5", "(none)"}}) {
    try {
      figs::read_run(d.path / name);
      FAIL() << name << " was read";
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find((d.path / name).string()), std::string::npos) << what;
      EXPECT_NE(what.find("layout_version " + found + ", expected 1"), std::string::npos) << what;
    }
  }
  write_synthetic_run_h5(d.path / "now.h5", {});
  EXPECT_NO_THROW(figs::read_run(d.path / "now.h5"));
}

TEST(RunFigures, HostileSceneStringsCannotRunGnuplotCommands) {
  TempDir d;
  const fs::path marker = d.path / "PWNED";
  const std::string hostile = "x'; system('touch " + marker.string() + "'); print '\n!touch " + marker.string() + "\n`touch " +
                              marker.string() + "` @x & <b>";
  write_synthetic_run_h5(d.path / "run.h5", {"shpb_brazilian", {{"wave", {{"preset", hostile}}}}, {}, 5, 30.0});
  const auto svgs = render_all(d.path, d.path / "figures");
  EXPECT_EQ(svgs.size(), 4u);
  EXPECT_FALSE(fs::exists(marker));
  // The title is the string itself, control characters as spaces.
  std::string shown = hostile;
  std::replace(shown.begin(), shown.end(), '\n', ' ');
  EXPECT_TRUE(svgs.at("gauges").has_text("shpb_brazilian, " + shown)) << svgs.at("gauges").texts[0];
}

TEST(DifFigure, OneSeriesPerWaveAndBetaPairWithTheTable7OverlayAndLiteratureCurves) {
  shpb::runner::Table t;
  t.title = "paper-like";
  t.rows = {dif_row("shpb_brazilian", "wave2", 318000, 318000, 31, 26), dif_row("shpb_brazilian", "wave2", 318000, 318000, 30, 25),
            dif_row("shpb_brazilian", "wave1", 0, 0, 10.4, 12)};
  t.rows.back().state = "running", t.rows.back().dynamic_strength_MPa.reset();  // not plotted yet
  ASSERT_TRUE(figs::is_paper_study(t));
  figs::DifFigureOptions o;
  o.literature = true;
  const Svg svg(figs::render_dif_figure(t, o, figs::Format::svg));
  EXPECT_TRUE(svg.has_text("strain rate, method (2) [1/s]"));
  EXPECT_TRUE(svg.has_text("DIF = dynamic / static strength [-]"));
  EXPECT_TRUE(svg.has_text("paper-like"));
  EXPECT_TRUE(svg.has_series("wave2 beta'=(318000, 318000)"));
  EXPECT_FALSE(svg.has_series("wave1 beta'=(0, 0)"));
  for (int w = 1; w <= 3; ++w)
    EXPECT_TRUE(svg.has_series("Table 7 (paper), wave " + std::to_string(w))) << w;
  EXPECT_TRUE(svg.has_text("31.8/159"));  // the beta' labels of the overlay points
  EXPECT_TRUE(svg.has_series("CEB-FIP 1990 (f_cm = 125 MPa)"));
  EXPECT_TRUE(svg.has_series("fib Model Code 2010"));
  EXPECT_EQ(svg.series.size(), 6u);

  // A fake study is not the paper's: no overlay unless asked; nothing plottable is an error.
  shpb::runner::Table fake{1, "fake", {dif_row("fake", "wave1", 0, 0, 12, 20)}};
  EXPECT_FALSE(figs::is_paper_study(fake));
  EXPECT_EQ(Svg(figs::render_dif_figure(fake, {}, figs::Format::svg)).series.size(), 1u);
  o = {};
  o.paper = figs::PaperOverlay::on;
  o.rate_method = 1;
  const Svg forced(figs::render_dif_figure(fake, o, figs::Format::svg));
  EXPECT_EQ(forced.series.size(), 4u);
  EXPECT_TRUE(forced.has_text("strain rate, method (1) [1/s]"));
  fake.rows[0].state = "queued", fake.rows[0].dynamic_strength_MPa.reset();
  EXPECT_THROW(figs::render_dif_figure(fake, {}, figs::Format::svg), std::runtime_error);
}

TEST(DifFigure, HostileStudyNameAndLabelsCannotRunGnuplotCommands) {
  TempDir d;
  const fs::path marker = d.path / "PWNED";
  const std::string name = "n'; system('touch " + marker.string() + "'); #\n!touch " + marker.string();
  shpb::runner::Table t{1, name, {dif_row("fake", "w' . system('touch " + marker.string() + "') . '", 0, 0, 12, 20)}};
  const Svg svg(figs::render_dif_figure(t, {}, figs::Format::svg));
  EXPECT_FALSE(fs::exists(marker));
  EXPECT_TRUE(svg.has_series("w' . system('touch " + marker.string() + "') . ' beta'=(0, 0)"));
}

TEST(DifFigure, EmbeddedTable7IsTheReferenceFile) {
  const auto& points = figs::paper_table7();
  ASSERT_EQ(points.size(), 18u);
  const auto lines = lines_of(fs::path(SHPB_SOURCE_DIR) / "studies/reference/paper_table7_dif.csv");
  EXPECT_EQ(points[0].wave, 1);
  EXPECT_DOUBLE_EQ(points[17].dif, 13);
  EXPECT_DOUBLE_EQ(points[17].rate[2], 950);
  EXPECT_DOUBLE_EQ(points[4].beta_s, 1590000);
  EXPECT_EQ(lines.back(), "3,1590000,1590000,140,256,635,950,13");
}

TEST(LiteratureDif, CebFip1990AndFibMc2010MeetTheirPublishedValues) {
  // Both are 1 at their static reference rates.
  EXPECT_NEAR(figs::ceb_fip_1990_tension_dif(3e-6, 125), 1.0, 1e-12);
  EXPECT_NEAR(figs::fib_mc2010_tension_dif(1e-6), 1.0, 1e-12);
  // fib MC2010 is continuous at 10 1/s: 1e7^0.018 = 0.0062 x 1e7^(1/3) = 1.336.
  EXPECT_NEAR(figs::fib_mc2010_tension_dif(10.0), 1.3363, 1e-3);
  EXPECT_NEAR(figs::fib_mc2010_tension_dif(10.0 * (1 + 1e-9)), figs::fib_mc2010_tension_dif(10.0), 2e-3);
  EXPECT_NEAR(figs::fib_mc2010_tension_dif(100.0), 0.0062 * std::cbrt(1e8), 1e-9);  // 2.88
  // CEB-FIP 1990 with f_cm = 10 MPa: delta = 1/16, log10(beta) = 7.11/16 - 2.33: its two branches meet
  // at 30 1/s within 1 % (as published, they are not exactly continuous).
  const double below = figs::ceb_fip_1990_tension_dif(30.0, 10), above = figs::ceb_fip_1990_tension_dif(30.0001, 10);
  EXPECT_NEAR(below, std::pow(1e7, 1.016 / 16), 1e-9);
  EXPECT_NEAR(above / below, 1.0, 0.01);
  // Stronger concrete is less rate-sensitive.
  EXPECT_LT(figs::ceb_fip_1990_tension_dif(100, 125), figs::ceb_fip_1990_tension_dif(100, 30));
}
