// Figures: each run figure is written from a run.h5 alone (synthetic files with known signals,
// tests/synthetic_run_h5.hpp) and has its axes, series and marked numbers (read back from the SVG); the
// study's DIF figure has one series per (wave, beta') group, the Table 7 overlay when the study is the
// paper's and the literature curves on request; the literature formulas meet their published values;
// hostile strings in scenes, study names and labels cannot run gnuplot commands.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <regex>
#include <set>
#include <sstream>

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
  const std::pair<const char*, const char*> entities[] = {
      {"&lt;", "<"}, {"&gt;", ">"}, {"&quot;", "\""}, {"&apos;", "'"}, {"&amp;", "&"}};
  for (const auto& [e, c] : entities)
    for (size_t p; (p = s.find(e)) != std::string::npos;) s.replace(p, std::string(e).size(), c);
  return s;
}

// What a gnuplot SVG shows: its text elements (axis labels, tick labels, key entries, labels) and the
// titles of its plot groups (one per series).
struct Svg {
  std::vector<std::string> texts, series;  // series: the titled plots (a notitle plot's is gnuplot_plot_N)
  struct KeyEntry {
    double x, font_px;  // where its text starts, its font size
    std::string text;
  };
  std::vector<KeyEntry> key;
  std::map<std::string, std::pair<double, double>> at;  // where each text is drawn (px, y downwards)
  std::vector<std::string> rotated;                     // texts drawn rotated
  double width = 0;                                     // the viewBox's
  explicit Svg(const std::string& svg) {
    static const std::regex text_re("<text[^>]*>([\\s\\S]*?)</text>"), tag_re("<[^>]+>"),
        series_re("<g id=\"gnuplot_plot_[0-9]+[a-z]?\" ><title>([\\s\\S]*?)</title>"),
        key_re(
            "<g id=\"gnuplot_plot_[0-9]+[a-z]?\" ><title>[^<]*</title>\\s*(<g[^>]*>\\s*</g>\\s*)*<g[^>]*>\\s*"
            "<g "
            "transform=\"translate\\(([0-9.]+),[0-9.]+\\)\"[^>]*font-size=\"([0-9.]+)\"[^>]*text-anchor=\"start\">\\s*<"
            "text>([^<]*)</text>"),
        box_re("viewBox=\"0 0 ([0-9.]+) [0-9.]+\""), untitled_re("gnuplot_plot_[0-9]+[a-z]?");
    for (std::sregex_iterator it(svg.begin(), svg.end(), text_re), end; it != end; ++it)
      texts.push_back(unescape(std::regex_replace((*it)[1].str(), tag_re, "")));
    for (std::sregex_iterator it(svg.begin(), svg.end(), series_re), end; it != end; ++it)
      if (!std::regex_match((*it)[1].str(), untitled_re)) series.push_back(unescape((*it)[1].str()));
    for (std::sregex_iterator it(svg.begin(), svg.end(), key_re), end; it != end; ++it)
      key.push_back({std::stod((*it)[2].str()), std::stod((*it)[3].str()), unescape((*it)[4].str())});
    static const std::regex placed_re(
        "<g transform=\"translate\\(([0-9.]+),([0-9.]+)\\)( rotate\\([^)]*\\))?\"[^>]*>\\s*<text>([^<]*)</text>");
    for (std::sregex_iterator it(svg.begin(), svg.end(), placed_re), end; it != end; ++it) {
      at[unescape((*it)[4].str())] = {std::stod((*it)[1].str()), std::stod((*it)[2].str())};
      if ((*it)[3].matched) rotated.push_back(unescape((*it)[4].str()));
    }
    std::smatch m;
    if (std::regex_search(svg, m, box_re)) width = std::stod(m[1].str());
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

shpb::runner::TableRow dif_row(const std::string& type, const json& wave, double bn, double bs, double dyn,
                               double rate2) {
  shpb::runner::TableRow r;
  r.state = "done";
  r.labels = {{"type", type}, {"wave", wave}, {"beta_n", bn}, {"beta_s", bs}, {"seed", 1}};
  r.dynamic_strength_MPa = dyn;
  r.static_strength_MPa = 10.0;
  r.strain_rate_1 = rate2 / 2, r.strain_rate_2 = rate2, r.strain_rate_3 = rate2 * 1.486;
  r.equilibrium_ok = true;
  return r;
}

// The (wave, beta') pair of the table row whose point is (rate, DIF), as text.
std::pair<std::string, std::string> script_point(const shpb::runner::Table& t, const std::pair<double, double>& xy) {
  for (const auto& r : t.rows)
    if (r.strain_rate_2 && std::fabs(*r.strain_rate_2 - xy.first) < 1e-6 * xy.first)
      return {r.labels["wave"], r.labels["beta_n"].dump() + "/" + r.labels["beta_s"].dump()};
  return {"?", "?"};
}

// The DIF figure drawn, with the gnuplot script it ran (SHPB_FIGURE_SCRIPT): each series of runs (a
// `notitle` plot of run*.dat) with its colour, its marker (pt and ps) and its first point.
struct Script {
  struct Run {
    std::string colour, marker;
    std::pair<double, double> first_point;
  };
  std::vector<Run> runs;
  std::vector<std::string> paper;  // paper*.dat plots
  Svg svg{""};
  Script(const shpb::runner::Table& t, const figs::DifFigureOptions& o) {
    TempDir d;
    const fs::path copy = d.path / "figure.gp";
    setenv("SHPB_FIGURE_SCRIPT", copy.c_str(), 1);
    const std::string out = figs::render_dif_figure(t, o, figs::Format::svg);
    unsetenv("SHPB_FIGURE_SCRIPT");
    svg = Svg(out);
    static const std::regex run_re(
        "'([^']*run[0-9]+\\.dat)' using 1:2 with linespoints lw [0-9.]+ pt ([0-9]+) ps ([0-9.]+) lc rgb "
        "'(#[0-9a-f]{6})' notitle"),
        paper_re("paper[0-9]\\.dat'");
    const std::string script = slurp(copy);
    for (std::sregex_iterator it(script.begin(), script.end(), run_re), end; it != end; ++it) {
      std::istringstream data(slurp(copy.string() + "." + fs::path((*it)[1].str()).filename().string()));
      Run r{(*it)[4].str(), (*it)[2].str() + "/" + (*it)[3].str(), {NAN, NAN}};
      data >> r.first_point.first >> r.first_point.second;
      runs.push_back(r);
    }
    for (std::sregex_iterator it(script.begin(), script.end(), paper_re), end; it != end; ++it)
      paper.push_back(it->str());
  }
};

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
  for (const char* s :
       {"incident wave", "reflected wave", "transmitted wave", "F_a (incident face)", "F_b (transmission face)"})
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
  EXPECT_TRUE(c.has_text("by break time [us]"));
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
  const std::string hostile = "x'; system('touch " + marker.string() + "'); print '\n!touch " + marker.string() +
                              "\n`touch " + marker.string() + "` @x & <b>";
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
  t.rows = {dif_row("shpb_brazilian", "wave2", 318000, 318000, 31, 26),
            dif_row("shpb_brazilian", "wave2", 318000, 318000, 30, 25),
            dif_row("shpb_brazilian", "wave1", 0, 0, 10.4, 12)};
  t.rows.back().state = "running", t.rows.back().dynamic_strength_MPa.reset();  // not plotted yet
  ASSERT_TRUE(figs::is_paper_study(t));
  figs::DifFigureOptions o;
  o.literature = true;
  const Script script(t, o);
  const Svg& svg = script.svg;
  EXPECT_TRUE(svg.has_text("strain rate, method (2) [1/s]"));
  EXPECT_TRUE(svg.has_text("DIF = dynamic / static strength [-]"));
  EXPECT_TRUE(svg.has_text("paper-like"));
  // The key: the three waves (the overlay's), the one beta' pair plotted, the seed spread of its two
  // wave 2 runs, the paper's points, the curves.
  for (const char* k : {"wave1", "wave2", "wave3", "beta' 31.8/31.8", "seed mean +- sd",
                        "Table 7 (paper), beta' x1e4 beside", "CEB-FIP 1990 (f_cm = 125 MPa)", "fib Model Code 2010"})
    EXPECT_TRUE(svg.has_series(k)) << k << " in " << ::testing::PrintToString(svg.series);
  EXPECT_FALSE(svg.has_series("beta' 0/0"));  // the running row
  EXPECT_EQ(svg.series.size(), 8u);
  EXPECT_EQ(script.runs.size(), 1u);  // one series of runs (two points)
  EXPECT_EQ(script.paper.size(), 3u);
  EXPECT_TRUE(svg.has_text("31.8/159"));  // the beta' labels of the overlay points, x1e4 as in the key

  // A fake study is not the paper's: no overlay unless asked; nothing plottable is an error.
  shpb::runner::Table fake{1, "fake", {dif_row("fake", "wave1", 0, 0, 12, 20)}};
  EXPECT_FALSE(figs::is_paper_study(fake));
  const Script plain(fake, {});
  EXPECT_EQ(plain.runs.size(), 1u);
  EXPECT_EQ(plain.svg.series.size(), 2u);  // wave1, beta' 0/0
  o = {};
  o.paper = figs::PaperOverlay::on;
  o.rate_method = 1;
  const Script forced(fake, o);
  EXPECT_EQ(forced.paper.size(), 3u);
  EXPECT_TRUE(forced.svg.has_text("strain rate, method (1) [1/s]"));
  fake.rows[0].state = "queued", fake.rows[0].dynamic_strength_MPa.reset();
  EXPECT_THROW(figs::render_dif_figure(fake, {}, figs::Format::svg), shpb::runner::NothingToPlot);
}

// The paper's whole Table 7 as a study: 18 series, each its own (colour, marker); a wave is one colour,
// a beta' pair one marker; every key entry is whole inside the figure; beta' is in 1e4 everywhere.
TEST(DifFigure, EighteenSeriesAreTellApartAndTheKeyIsWholeInOneUnit) {
  shpb::runner::Table t{1, "Table 7", {}};
  for (const auto& p : figs::paper_table7())
    t.rows.push_back(dif_row("shpb_brazilian", "wave" + std::to_string(p.wave), p.beta_n, p.beta_s, p.dif * 10,
                             20.0 + static_cast<double>(t.rows.size())));  // a rate of its own: the row's key
  const Script script(t, {});
  ASSERT_EQ(script.runs.size(), 18u);
  std::set<std::string> styles;
  std::map<std::string, std::set<std::string>> colour_of_wave, marker_of_beta;
  for (size_t i = 0; i < 18; ++i) {
    const auto& r = script.runs[i];
    styles.insert(r.colour + " " + r.marker);
    const auto& p = script_point(t, r.first_point);
    colour_of_wave[p.first].insert(r.colour);
    marker_of_beta[p.second].insert(r.marker);
  }
  EXPECT_EQ(styles.size(), 18u) << "two series look the same";
  EXPECT_EQ(colour_of_wave.size(), 3u);
  for (const auto& [w, c] : colour_of_wave) EXPECT_EQ(c.size(), 1u) << w;
  EXPECT_EQ(marker_of_beta.size(), 7u);  // Table 7 has 7 beta' pairs
  for (const auto& [b, m] : marker_of_beta) EXPECT_EQ(m.size(), 1u) << b;
  // The key: 3 waves, 7 pairs, the paper's points; every entry's text ends inside the figure.
  for (const char* k : {"beta' 0/0", "beta' 12.7/12.7", "beta' 25.4/25.4", "beta' 31.8/31.8", "beta' 31.8/159",
                        "beta' 159/31.8", "beta' 159/159"})
    EXPECT_TRUE(script.svg.has_series(k)) << k << " in " << ::testing::PrintToString(script.svg.series);
  ASSERT_GT(script.svg.width, 0);
  ASSERT_FALSE(script.svg.key.empty());
  for (const auto& [x, px, text] : script.svg.key)  // Helvetica: digits 0.56 em, most letters less
    EXPECT_LE(x + 0.56 * px * static_cast<double>(text.size()), script.svg.width) << "'" << text << "' is clipped";
  // No beta' in raw units anywhere: not in the key, not beside the paper's points.
  for (const auto& text : script.svg.texts) {
    EXPECT_EQ(text.find("127000"), std::string::npos) << text;
    EXPECT_EQ(text.find("1590000"), std::string::npos) << text;
  }
  for (const auto& text : script.svg.series) EXPECT_EQ(text.find("318000"), std::string::npos) << text;
}

TEST(DifFigure, HostileStudyNameAndLabelsCannotRunGnuplotCommands) {
  TempDir d;
  const fs::path marker = d.path / "PWNED";
  const std::string name = "n'; system('touch " + marker.string() + "'); #\n!touch " + marker.string();
  shpb::runner::Table t{1, name, {dif_row("fake", "w' . system('touch " + marker.string() + "') . '", 0, 0, 12, 20)}};
  const Svg svg(figs::render_dif_figure(t, {}, figs::Format::svg));
  EXPECT_FALSE(fs::exists(marker));
  EXPECT_TRUE(svg.has_series("w' . system('touch " + marker.string() + "') . '"));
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

// A run.h5 is hostile input: each broken file is refused before anything is allocated or drawn, by an
// error naming the file, the dataset or field and what was expected, and no figure file is left.
TEST(RunFigures, HostileRunFilesAreRefusedByNameBeforeAnythingIsReadOrDrawn) {
  TempDir d;
  const std::pair<Hostile, std::string> cases[] = {
      {Hostile::huge_contiguous, "dataset /specimen/stress declares 8589934592 rows (at most 8388608)"},
      {Hostile::huge_chunked, "dataset /specimen/stress declares 8589934592 rows (at most 8388608)"},
      {Hostile::unstored, "dataset /specimen/stress declares 1048576 values but the file stores 0 of them"},
      {Hostile::nan_sample, "dataset /specimen/stress value 700 is NaN (expected finite numbers)"},
      {Hostile::string_dataset, "dataset /gauges/time is not of 64-bit floats"},
      {Hostile::int_dataset, "dataset /faces/b/force is not of 64-bit floats"},
      {Hostile::short_group, "dataset /faces/b/force has 1600 rows but /faces/b/time has 1601 (expected the same)"},
      {Hostile::cracks_over_count, "/cracks holds 40 break events but the result declares 3 broken bonds"},
      {Hostile::bad_mode, "dataset /cracks/mode value 5 is 7.000000 (expected 1 tension or 2 shear)"},
      {Hostile::result_types, "result field equilibrium_ok is \"yes\" (expected true or false)"},
  };
  for (const auto& [what, message] : cases) {
    const fs::path h5 = d.path / ("hostile" + std::to_string(static_cast<int>(what)) + ".h5");
    write_hostile_run_h5(h5, what);
    EXPECT_LT(fs::file_size(h5), 300000u) << message;  // a small file, whatever it declares
    const auto t0 = std::chrono::steady_clock::now();
    try {
      figs::write_run_figures(figs::read_run(h5), figs::Format::svg, d.path / "out");
      ADD_FAILURE() << "read: " << message;
    } catch (const figs::RunFileError& e) {
      EXPECT_EQ(std::string(e.what()).rfind(h5.string() + ": ", 0), 0u) << e.what();
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
    }
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0) << message;
    EXPECT_FALSE(fs::exists(d.path / "out")) << message;
  }
  // Named as the caller says (a server names no path of its own).
  try {
    figs::read_run(d.path / ("hostile" + std::to_string(static_cast<int>(Hostile::nan_sample)) + ".h5"),
                   "run 7's run.h5");
    FAIL();
  } catch (const figs::RunFileError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("run 7's run.h5: dataset /specimen/stress value 700 is NaN", 0), 0u)
        << e.what();
    EXPECT_EQ(std::string(e.what()).find(d.path.string()), std::string::npos) << e.what();
  }
}

// A figure that cannot be written (a folder in its place) leaves none of the others behind.
TEST(RunFigures, AFailedWriteLeavesNoFigureBehind) {
  TempDir d;
  write_synthetic_run_h5(d.path / "run.h5", {});
  fs::create_directories(d.path / "out" / "stress.svg");  // the third figure's place
  EXPECT_THROW(figs::write_run_figures(figs::read_run(d.path / "run.h5"), figs::Format::svg, d.path / "out"),
               std::runtime_error);
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(d.path / "out")) files += e.is_regular_file();
  EXPECT_EQ(files, 0u);
}

// What the run figures place stays where it belongs: the wave labels inside the axes, the keys of the
// gauges and faces below them (over the axes the faces' key covered F_b), the crack map's colour-bar
// unit in the panel's title (a rotated bar title sat over the bar's tick labels).
TEST(RunFigures, LabelsStayInsideTheAxesAndKeysAndTitlesCoverNothing) {
  TempDir d;
  write_synthetic_run_h5(d.path / "run.h5", {});
  const figs::RunData run = figs::read_run(d.path / "run.h5");
  const fs::path copy = d.path / "figure.gp";
  setenv("SHPB_FIGURE_SCRIPT", copy.c_str(), 1);
  const Svg gauges(figs::render_run_figure(*figs::find_run_figure("gauges"), run, figs::Format::svg));
  const std::string script = slurp(copy);
  const Svg faces(figs::render_run_figure(*figs::find_run_figure("faces"), run, figs::Format::svg));
  const Svg cracks(figs::render_run_figure(*figs::find_run_figure("cracks_face"), run, figs::Format::svg));
  unsetenv("SHPB_FIGURE_SCRIPT");
  // Labels: each within the y range with a tenth of it to spare, right-aligned in the right quarter.
  std::smatch m;
  ASSERT_TRUE(std::regex_search(script, m, std::regex("set yrange \\[([-0-9.e]+):([-0-9.e]+)\\]")));
  const double y0 = std::stod(m[1].str()), y1 = std::stod(m[2].str());
  ASSERT_TRUE(std::regex_search(script, m, std::regex("set xrange \\[([-0-9.e]+):([-0-9.e]+)\\]")));
  const double x0 = std::stod(m[1].str()), x1 = std::stod(m[2].str());
  static const std::regex label_re("set label '([a-z]+)' at ([-0-9.e]+),([-0-9.e]+) (left|right) offset");
  int labels = 0;
  for (std::sregex_iterator it(script.begin(), script.end(), label_re), end; it != end; ++it, ++labels) {
    const double x = std::stod((*it)[2].str()), y = std::stod((*it)[3].str());
    EXPECT_GE(y, y0 + 0.1 * (y1 - y0)) << (*it)[1];
    EXPECT_LE(y, y1 - 0.1 * (y1 - y0)) << (*it)[1];
    EXPECT_EQ((*it)[4].str(), x > x0 + 0.75 * (x1 - x0) ? "right" : "left") << (*it)[1];
  }
  EXPECT_EQ(labels, 3);
  // Keys below the x axis label.
  for (const auto& [svg, xlabel] :
       {std::pair<const Svg*, std::string>{&gauges, "time [us]"}, {&faces, "time at the faces [us]"}}) {
    ASSERT_TRUE(svg->at.count(xlabel)) << xlabel;
    ASSERT_FALSE(svg->key.empty());
    for (const auto& k : svg->key) {
      ASSERT_TRUE(svg->at.count(k.text)) << k.text;
      EXPECT_GT(svg->at.at(k.text).second, svg->at.at(xlabel).second) << "'" << k.text << "' is not below the axes";
    }
  }
  EXPECT_TRUE(faces.has_text("F_b (transmission face)"));
  // The crack map: no rotated colour-bar title; the unit in the right panel's title.
  EXPECT_TRUE(cracks.has_text("by break time [us]"));
  for (const auto& t : cracks.rotated) EXPECT_EQ(t.find("break time"), std::string::npos) << t;
}
