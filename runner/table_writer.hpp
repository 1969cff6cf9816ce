// runner/table_writer: the export formats of the DIF table, one file each behind one interface, and
// the registry that `shpb study export`, `study run` and GET /api/studies/{id}/table read.
//
// Adding a format: a new runner/export_FORMAT.cpp that defines a TableWriter and a
// `const TableWriter& FORMAT_writer()` returning it, and one line in table_writers() (table_writer.cpp)
// plus one in runner/CMakeLists.txt.
// Escaping: every string a writer writes (headers, labels, states, titles) is escaped for its format by
// that format's file; numbers are written by the writer's own printf. The hostile-string tests in
// tests/test_runner_export.cpp pin the exact output of each format.
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include "runner/table.hpp"

namespace shpb::runner {

struct ExportOptions {
  bool summary = false;  // the per-point mean/std table instead of the per-run one (has_summary() only)
  int rate_method = 2;   // figures: which strain rate is the x axis (1, 2 or 3)
};

class TableWriter {
 public:
  virtual ~TableWriter() = default;
  virtual std::string name() const = 0;                            // --format / ?format= value: "md"
  virtual std::vector<std::string> aliases() const { return {}; }  // also accepted: "markdown"
  virtual std::string extension() const = 0;                       // file extension, no dot: "md"
  virtual std::string content_type() const = 0;                    // for HTTP
  virtual bool has_summary() const { return true; }                // false: one output holds runs and summary
  virtual bool is_figure() const { return false; }                 // drawn by an outside program; not served over HTTP
  // Throws std::runtime_error with a readable reason (a figure with nothing to plot, gnuplot missing).
  virtual void write(const Table& table, const ExportOptions& options, std::ostream& out) const = 0;
};

// Every format, in the order exports are listed and written.
const std::vector<const TableWriter*>& table_writers();
// By name or alias; nullptr when unknown.
const TableWriter* find_table_writer(const std::string& name);
// "csv, md, tex or json" (figures too when with_figures): for help and error messages.
std::string table_writer_names(bool with_figures, const std::string& last_separator = " or ");
// The writer's output as a string.
std::string render(const TableWriter& writer, const Table& table, const ExportOptions& options = {});

}  // namespace shpb::runner
