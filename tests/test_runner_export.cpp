// The DIF table on a small fixture: exact CSV, Markdown and LaTeX text, JSON values, seed statistics,
// and the gnuplot SVG, each through the writer registry.
#include <gtest/gtest.h>

#include "runner/store.hpp"
#include "runner/table_writer.hpp"
#include "tests/fake_scene_ops.hpp"
#include "tests/service_test_util.hpp"

using nlohmann::json;
using namespace shpb::runner;
using shpb::testing::TempDir;

namespace {

std::string as(const std::string& format, const Table& table, bool summary = false) {
  const TableWriter* w = find_table_writer(format);
  EXPECT_TRUE(w) << format;
  ExportOptions o;
  o.summary = summary;
  return w ? render(*w, table, o) : std::string();
}

// wave1 beta'=0 with seeds 1 and 2, wave2 beta'=127000 with seed 1; static references 10 and 12.5 MPa.
struct Fixture {
  TempDir dir;
  Store store{dir.path, shpb::testing::fake_result_schema()};
  int64_t id = 0;
  Fixture() {
    const json spec = {
        {"base", {{"type", "fake"}}},
        {"rows",
         {{{"wave.preset", "wave1"}, {"contact.beta_n", 0}, {"contact.beta_s", 0}, {"specimen.seed", 1}},
          {{"wave.preset", "wave1"}, {"contact.beta_n", 0}, {"contact.beta_s", 0}, {"specimen.seed", 2}},
          {{"wave.preset", "wave2"}, {"contact.beta_n", 127000}, {"contact.beta_s", 127000}, {"specimen.seed", 1}}}}};
    auto plan = plan_study(spec, shpb::testing::fake_scene_ops());
    id = store.catalog().submit(*plan.plan).study_id;
    while (auto c = store.queue().claim("t", 10)) {
      const json& s = c->scene;
      const int seed = s["specimen"]["seed"];
      json r = {{"wall_s", 1.25}, {"energy_error", 0.002}};
      if (s["type"] == "fake_static") {
        r["peak_stress_MPa"] = seed == 1 ? 10.0 : 12.5;
      } else {
        const bool w2 = s["wave"]["preset"] == "wave2";
        r["dynamic_strength_MPa"] = w2 ? 24.4 : (seed == 1 ? 11.8 : 13.0);
        r["strain_rate_1_per_s"] = w2 ? 27.9 : 12.3;
        r["strain_rate_2_per_s"] = w2 ? 42.2 : 31.5;
        r["strain_rate_3_per_s"] = w2 ? 62.7 : 45.7;
        r["loading_rate_GPa_per_s"] = w2 ? 150.0 : 75.5;
        r["equilibrium_error"] = w2 ? 0.25 : 0.05;
        r["equilibrium_ok"] = !w2;
      }
      EXPECT_TRUE(store.queue().complete(*c, r, ""));
    }
  }
  Table table() { return {id, "fixture", store.reports().table_rows(id)}; }
};

}  // namespace

TEST(Export, CsvHasUnitsInHeadersAndExactValues) {
  Fixture f;
  const std::string csv = as("csv", f.table());
  EXPECT_EQ(
      csv,
      "run,wave,beta_n,beta_s,seed,dynamic_strength_MPa,static_strength_MPa,strain_rate_1_per_s,strain_rate_2_per_s,"
      "strain_rate_3_per_s,loading_rate_GPa_per_s,DIF,dif_is_lower_bound,equilibrium_error,equilibrium_ok,run_time_s,"
      "energy_error,state\n"
      "3,wave1,0,0,1,11.8,10,12.3,31.5,45.7,75.5,1.18,,0.05,true,1.25,0.002,done\n"
      "4,wave1,0,0,2,13,12.5,12.3,31.5,45.7,75.5,1.04,,0.05,true,1.25,0.002,done\n"
      "5,wave2,127000,127000,1,24.4,10,27.9,42.2,62.7,150,2.44,,0.25,false,1.25,0.002,done\n");
}

TEST(Export, MarkdownAndLatexTables) {
  Fixture f;
  const Table t = f.table();
  const std::string md = as("md", t);
  EXPECT_EQ(
      md,
      "| run | wave | beta'_n | beta'_s | seed | dynamic strength (MPa) | static strength (MPa) | strain rate 1 (1/s) "
      "| "
      "strain rate 2 (1/s) | strain rate 3 (1/s) | loading rate (GPa/s) | DIF | DIF is a lower bound | equilibrium "
      "error | equilibrium ok | "
      "run time (s) | energy error | state |\n"
      "| ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | --- | ---: | "
      "---: | --- |\n"
      "| 3 | wave1 | 0 | 0 | 1 | 11.8 | 10 | 12.3 | 31.5 | 45.7 | 75.5 | 1.18 |  | 0.05 | yes | 1.25 | 0.002 | done |\n"
      "| 4 | wave1 | 0 | 0 | 2 | 13 | 12.5 | 12.3 | 31.5 | 45.7 | 75.5 | 1.04 |  | 0.05 | yes | 1.25 | 0.002 | done |\n"
      "| 5 | wave2 | 127000 | 127000 | 1 | 24.4 | 10 | 27.9 | 42.2 | 62.7 | 150 | 2.44 |  | 0.25 | no | 1.25 | 0.002 | "
      "done |\n");
  const std::string tex = as("tex", t);
  EXPECT_EQ(tex.substr(0, 37), "\\begin{tabular}{rlrrrrrrrrrrlrlrrl}\n\\");
  EXPECT_NE(tex.find("\\toprule\nrun & wave & $\\beta'_n$ & $\\beta'_s$ & seed & $\\sigma_d$ (MPa)"),
            std::string::npos);
  EXPECT_NE(tex.find("\\midrule\n3 & wave1 & 0 & 0 & 1 & 11.8 & 10 & 12.3 & 31.5 & 45.7 & 75.5 & 1.18 & -- & 0.05 & "
                     "yes & 1.25 & 0.002 & done \\\\\n"),
            std::string::npos);
  EXPECT_NE(tex.find("\\bottomrule\n\\end{tabular}\n"), std::string::npos);
  EXPECT_EQ(tex.find('|'), std::string::npos);  // booktabs: no vertical rules
}

TEST(Export, SummaryGivesMeanAndSampleStdOverSeeds) {
  Fixture f;
  const auto s = summarize(f.table().rows);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].n, 2);
  EXPECT_NEAR(*s[0].dynamic_strength.mean, 12.4, 1e-12);
  EXPECT_NEAR(*s[0].dynamic_strength.std, std::sqrt(0.72), 1e-12);  // (0.6^2 + 0.6^2) / 1
  EXPECT_NEAR(*s[0].dif.mean, (1.18 + 1.04) / 2, 1e-12);
  EXPECT_NEAR(*s[0].dif.std, std::sqrt(2 * 0.07 * 0.07), 1e-12);
  EXPECT_EQ(s[1].n, 1);
  EXPECT_FALSE(s[1].dif.std);
  EXPECT_TRUE(has_repeats(s));
  const std::string csv = as("csv", f.table(), true);
  EXPECT_EQ(
      csv.substr(0, csv.find('\n')),
      "wave,beta_n,beta_s,n,n_lower_bound,dynamic_strength_MPa_mean,dynamic_strength_MPa_std,static_strength_MPa_mean,"
      "static_strength_MPa_std,strain_rate_1_per_s_mean,strain_rate_1_per_s_std,strain_rate_2_per_s_mean,"
      "strain_rate_2_per_s_std,strain_rate_3_per_s_mean,strain_rate_3_per_s_std,loading_rate_GPa_per_s_mean,"
      "loading_rate_GPa_per_s_std,DIF_mean,DIF_std");
  EXPECT_NE(csv.find("\nwave1,0,0,2,0,12.4,0.848528,11.25,1.76777,12.3,0,"), std::string::npos) << csv;
}

TEST(Export, JsonCarriesRunsAndSummary) {
  Fixture f;
  const json j = json::parse(as("json", f.table()));
  EXPECT_EQ(j["study"], f.id);
  ASSERT_EQ(j["runs"].size(), 3u);
  EXPECT_DOUBLE_EQ(j["runs"][2]["DIF"].get<double>(), 2.44);
  EXPECT_EQ(j["runs"][2]["equilibrium_ok"], false);
  EXPECT_EQ(j["runs"][0]["state"], "done");
  EXPECT_EQ(j["summary"][0]["n"], 2);
  EXPECT_EQ(j["columns"].size(), 18u);
}

TEST(Export, UnfinishedRunsHaveEmptyCellsAndNoDif) {
  TempDir dir;
  Store store(dir.path, shpb::testing::fake_result_schema());
  auto plan = plan_study({{"base", {{"type", "fake"}}}}, shpb::testing::fake_scene_ops());
  const auto id = store.catalog().submit(*plan.plan).study_id;
  const std::string csv = as("csv", {id, "", store.reports().table_rows(id)});
  EXPECT_EQ(csv.substr(csv.find('\n') + 1), "2,wave1,0,0,1,,,,,,,,,,,,,queued\n");
}

TEST(Export, SvgFigureIsDrawnByGnuplot) {
  Fixture f;
  const std::string svg = as("svg", f.table());
  EXPECT_NE(svg.find("<svg"), std::string::npos);
  EXPECT_NE(svg.find("wave2 beta'=(127000, 127000)"), std::string::npos);
  EXPECT_NE(svg.find("DIF"), std::string::npos);
}

// Hostile strings: every format escapes what it writes (exact text), and the figure's gnuplot script
// runs no command a study name or label smuggles in.
namespace {

const std::string kHostile = "a\"b,c|d&e%f\\g$h#i_j{k}l;m\nn<script>o[p](q)`r`*s*~t^u";
const std::string kFormula = "=cmd|' /C calc'!A0";

Table hostile_table() {
  Table t;
  t.study_id = 3;
  TableRow a;
  a.run_id = 7;
  a.state = "done";
  a.error = kHostile;
  a.labels = {{"wave", kHostile}, {"beta_n", 0}, {"beta_s", 0}, {"seed", 1}};
  TableRow b = a;
  b.run_id = 8;
  b.labels["wave"] = kFormula;
  t.rows = {a, b};
  return t;
}

std::string body_of(const std::string& text, size_t header_lines) {
  size_t at = 0;
  for (size_t i = 0; i < header_lines; ++i) at = text.find('\n', at) + 1;
  return text.substr(at);
}

}  // namespace

TEST(ExportEscaping, CsvQuotesAndDefusesFormulas) {
  EXPECT_EQ(body_of(as("csv", hostile_table()), 1),
            "7,\"a\"\"b,c|d&e%f\\g$h#i_j{k}l;m\nn<script>o[p](q)`r`*s*~t^u\",0,0,1,,,,,,,,,,,,,done\n"
            "8,'=cmd|' /C calc'!A0,0,0,1,,,,,,,,,,,,,done\n");
}

TEST(ExportEscaping, MarkdownKeepsOneCellPerColumnAndNoHtml) {
  EXPECT_EQ(body_of(as("md", hostile_table()), 2),
            "| 7 | a\"b,c\\|d&amp;e%f\\\\g\\$h#i_j{k}l;m<br>n&lt;script&gt;o\\[p\\](q)\\`r\\`\\*s\\*\\~t^u | 0 | 0 | 1 "
            "|  |  |  |  |  |  |  |  |  |  |  |  | done |\n"
            "| 8 | =cmd\\|' /C calc'!A0 | 0 | 0 | 1 |  |  |  |  |  |  |  |  |  |  |  |  | done |\n");
}

TEST(ExportEscaping, LatexEscapesEverySpecial) {
  const std::string tex = as("tex", hostile_table());
  EXPECT_NE(
      tex.find("\\midrule\n7 & a\"b,c\\textbar{}d\\&e\\%f\\textbackslash{}g\\$h\\#i\\_j\\{k\\}l;m "
               "n\\textless{}script\\textgreater{}o[p](q)`r`*s*\\textasciitilde{}t\\textasciicircum{}u & 0 & 0 & 1 & "
               "-- & -- & -- & -- & -- & -- & -- & -- & -- & -- & -- & -- & done \\\\\n"
               "8 & =cmd\\textbar{}' /C calc'!A0 & 0 & 0 & 1 & "),
      std::string::npos)
      << tex;
  EXPECT_EQ(tex.find('|'), std::string::npos);
}

TEST(ExportEscaping, JsonStringsRoundTrip) {
  const std::string text = as("json", hostile_table());
  EXPECT_NE(text.find("\"wave\": \"a\\\"b,c|d&e%f\\\\g$h#i_j{k}l;m\\nn<script>o[p](q)`r`*s*~t^u\""), std::string::npos)
      << text;
  const json j = json::parse(text);
  EXPECT_EQ(j["runs"][0]["wave"], kHostile);
  EXPECT_EQ(j["runs"][0]["error"], kHostile);
  EXPECT_EQ(j["runs"][1]["wave"], kFormula);
}

TEST(ExportEscaping, GnuplotRunsNoCommandFromTheTitleOrALabel) {
  TempDir dir;
  const auto marker = [&](int i) { return (dir.path / ("injected" + std::to_string(i))).string(); };
  Table t = hostile_table();
  for (auto& r : t.rows) {
    r.dynamic_strength_MPa = 20;
    r.static_strength_MPa = 10;
    r.strain_rate_2 = 30;
  }
  t.rows[1].labels["wave"] = "w' noenhanced, system('touch " + marker(1) + "') title 'z";
  t.rows[1].strain_rate_2 = 40;
  t.title = "x\" noenhanced; system(\"touch " + marker(2) + "\"); set title \"y '; system('touch " + marker(3) +
            "'); ` touch " + marker(4) + "` \\\nsystem(\"touch " + marker(5) + "\") <script>alert(1)</script>";
  const std::string svg = as("svg", t);
  EXPECT_NE(svg.find("<svg"), std::string::npos);
  for (int i = 1; i <= 5; ++i) EXPECT_FALSE(std::filesystem::exists(marker(i))) << "command " << i << " ran";
  EXPECT_EQ(svg.find("<script"), std::string::npos);
  EXPECT_NE(svg.find("&lt;script>alert(1)&lt;/script>"), std::string::npos) << svg;  // gnuplot writes &lt; itself
  EXPECT_NE(svg.find("system('touch " + marker(1) + "')"), std::string::npos);       // the label, shown as text
}

TEST(ExportRegistry, EveryFormatHasOneWriterFoundByNameOrAlias) {
  EXPECT_EQ(table_writer_names(true), "csv, md, tex, json or svg");
  EXPECT_EQ(table_writer_names(false), "csv, md, tex or json");
  EXPECT_EQ(find_table_writer("markdown"), find_table_writer("md"));
  EXPECT_EQ(find_table_writer("latex"), find_table_writer("tex"));
  EXPECT_EQ(find_table_writer("xls"), nullptr);
  EXPECT_TRUE(find_table_writer("svg")->is_figure());
}
