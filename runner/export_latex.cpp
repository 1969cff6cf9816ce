// runner/export_latex: the DIF table as a LaTeX tabular (booktabs rules, no vertical rules), numbers to
// 4 significant digits, booleans as yes/no, empty cells as --, headers the column's TeX markup (or its
// label as text) with "(unit)"; summary: "... mean", "... s.d.".
// Escaping (tex_escape): the ten LaTeX specials and the characters OT1 fonts misprint:
// # $ % & _ { } get a backslash; \ ~ ^ < > | become \textbackslash{} \textasciitilde{}
// \textasciicircum{} \textless{} \textgreater{} \textbar{}; CR and LF become spaces (a blank line would
// end the paragraph inside the tabular). The column markup in table.cpp is trusted TeX and not escaped.
#include <ostream>

#include "runner/table_writer.hpp"

namespace shpb::runner {

namespace {

std::string tex_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '\\':
        out += "\\textbackslash{}";
        break;
      case '~':
        out += "\\textasciitilde{}";
        break;
      case '^':
        out += "\\textasciicircum{}";
        break;
      case '<':
        out += "\\textless{}";
        break;
      case '>':
        out += "\\textgreater{}";
        break;
      case '|':
        out += "\\textbar{}";
        break;
      case '\r':
      case '\n':
        out += ' ';
        break;
      case '#':
      case '$':
      case '%':
      case '&':
      case '_':
      case '{':
      case '}':
        out += '\\';
        out += c;
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string header(const GridColumn& g) {
  const Column& c = *g.column;
  std::string h =
      (c.tex.empty() ? tex_escape(c.label) : c.tex) + (c.unit.empty() ? "" : " (" + tex_escape(c.unit) + ")");
  if (g.statistic == Statistic::mean) h += " mean";
  if (g.statistic == Statistic::std) h += " s.d.";
  return h;
}

class LatexWriter : public TableWriter {
 public:
  std::string name() const override { return "tex"; }
  std::vector<std::string> aliases() const override { return {"latex"}; }
  std::string extension() const override { return "tex"; }
  std::string content_type() const override { return "application/x-tex; charset=utf-8"; }
  void write(const Table& table, const ExportOptions& options, std::ostream& o) const override {
    const Grid g = options.summary ? summary_grid(table) : run_grid(table);
    o << "\\begin{tabular}{";
    for (const auto& c : g.columns) o << (c.right_aligned() ? "r" : "l");
    o << "}\n\\toprule\n";
    for (size_t i = 0; i < g.columns.size(); ++i) o << (i ? " & " : "") << header(g.columns[i]);
    o << " \\\\\n\\midrule\n";
    for (const auto& row : g.rows) {
      for (size_t i = 0; i < row.size(); ++i) {
        const std::string cell = cell_text(row[i], g.columns[i].column->kind, 4, "yes", "no");
        o << (i ? " & " : "") << (cell.empty() ? "--" : tex_escape(cell));
      }
      o << " \\\\\n";
    }
    o << "\\bottomrule\n\\end{tabular}\n";
  }
};

}  // namespace

const TableWriter& latex_writer() {
  static const LatexWriter w;
  return w;
}

}  // namespace shpb::runner
