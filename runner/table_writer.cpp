// runner/table_writer: see table_writer.hpp. The registry: one line per format.
#include "runner/table_writer.hpp"

#include <sstream>

namespace shpb::runner {

const TableWriter& csv_writer();       // runner/export_csv.cpp
const TableWriter& markdown_writer();  // runner/export_markdown.cpp
const TableWriter& latex_writer();     // runner/export_latex.cpp
const TableWriter& json_writer();      // runner/export_json.cpp
const TableWriter& svg_writer();       // runner/export_svg.cpp (gnuplot)

const std::vector<const TableWriter*>& table_writers() {
  static const std::vector<const TableWriter*> all = {
      &csv_writer(), &markdown_writer(), &latex_writer(), &json_writer(), &svg_writer(),
  };
  return all;
}

const TableWriter* find_table_writer(const std::string& name) {
  for (const TableWriter* w : table_writers()) {
    if (w->name() == name) return w;
    for (const auto& a : w->aliases())
      if (a == name) return w;
  }
  return nullptr;
}

std::string table_writer_names(bool with_figures, const std::string& last_separator) {
  std::vector<std::string> names;
  for (const TableWriter* w : table_writers())
    if (with_figures || !w->is_figure()) names.push_back(w->name());
  std::string out;
  for (size_t i = 0; i < names.size(); ++i)
    out += (i == 0 ? "" : i + 1 == names.size() ? last_separator : ", ") + names[i];
  return out;
}

std::string render(const TableWriter& writer, const Table& table, const ExportOptions& options) {
  std::ostringstream out;
  writer.write(table, options, out);
  return out.str();
}

}  // namespace shpb::runner
