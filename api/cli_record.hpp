// api/cli_record: `shpb record import` and `shpb record analyse` (lab records in, the model's analysis
// on them out; solver/records). One call puts the group on the command tree (api/cli.cpp).
#pragma once

#include <iosfwd>
#include <string>

#include "api/cli_flags.hpp"
#include "solver/records/lab_record.hpp"

namespace shpb::api {

// The definitions `shpb record analyse` analyses in (and a fit's record target, api/cli_fit.cpp):
// the record's own (chosen at import); a named set ("model" | "isrm", "" none) replaces them but
// keeps the analysis window and the rise window; then each option given ("" or 0: not given).
solver::records::AnalysisOptions analysis_choices(const solver::records::AnalysisOptions& imported,
                                                  const std::string& definitions, const std::string& stress,
                                                  const std::string& strain_rate, const std::string& loading_rate,
                                                  double rise_from, double rise_to);

void add_record_commands(CLI::App& root, std::ostream& out, std::ostream& err, Chosen& chosen);

}  // namespace shpb::api
