// runner/result_schema: which keys of a run's result.json the runner stores and aggregates, as named
// by the solver side (api/solver_ops.cpp for the real solver, tests/fake_scene_ops.cpp for the fake).
//
// The runner has a slot for each quantity the DIF table needs (a column of the run table, a field of
// TableRow); the schema says under which result.json key, in which unit, the solver reports it. The
// runner never spells a result key itself. check_result_schema() refuses a schema whose unit is not the
// unit of the slot (so a solver that switched to kPa is an error at start, not a wrong table), or that
// leaves a key empty.
// Units: "MPa", "1/s", "GPa/s", "s", "1" (dimensionless), "bool" (a JSON boolean), "text" (a string).
//
// check_result() is the gate of every completed result, whoever computed it (a local worker's child,
// a remote worker's HTTP complete): each slot's key, when present, must hold its type (a JSON number,
// a boolean for "bool", a string of at most 1000 characters for "text") with a finite value in the
// slot's range (strengths and times >= 0); a key may be absent (a static run reports no strain rates),
// except the strength the run's kind exists for: a dynamic run (one with a static reference) must
// report its dynamic strength and a static run its peak stress, or its DIF cell would stay empty under
// a run stored as done. Anything else refuses the whole result before a byte is stored. The slots are one table in
// result_schema.cpp (name, member, unit, range, optional): a new slot is one row there and one field
// here. The lower-bound slots are optional: a solver that does not report them leaves their key empty.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace shpb::runner {

struct ResultField {
  std::string key;   // the key in result.json
  std::string unit;  // as the solver reports it
};

struct ResultSchema {
  ResultField dynamic_strength;  // dynamic run: peak specimen stress, MPa
  ResultField static_strength;   // static reference run: peak stress, MPa (the DIF denominator)
  ResultField strain_rate_1;     // the paper's three strain-rate methods, 1/s
  ResultField strain_rate_2;
  ResultField strain_rate_3;
  ResultField loading_rate;       // GPa/s
  ResultField equilibrium_error;  // 1
  ResultField equilibrium_ok;     // bool
  ResultField wall_time;          // s, the run's computing time
  ResultField energy_error;       // 1
  // Optional (an empty key: the solver does not report it; the table's cell stays empty):
  ResultField dif_lower_bound;         // bool: the strength (and so the DIF) is only a lower bound
  ResultField dif_bound_reason;        // text: why, when it is
  ResultField record_transmitted_rms;  // 1: a record-driven run's transmitted-wave RMS over the recorded peak
};

// The schema of the result keys named in solver/io/result_keys.hpp: what the solver writes, and the
// test fake too.
ResultSchema result_keys_schema();

// One readable error per bad field ("dynamic_strength: unit is 'kPa', the store keeps MPa"); empty = ok.
std::vector<std::string> check_result_schema(const ResultSchema& schema);

// What the store knows of a run (its run.kind column): which strength its result must hold. unknown
// (a claim from a server that does not say) requires none; the server's own check still does.
enum class RunKind { unknown, dynamic, static_test };
// "dynamic" and "static" (the store's words) to their kind; anything else is unknown.
RunKind run_kind_from_text(const std::string& text);
const char* run_kind_text(RunKind kind);  // "dynamic", "static", "" for unknown

struct ResultProblem {
  std::string key;      // the result.json key ("dynamic_strength_MPa"), "" for the result itself
  std::string message;  // the value and what was expected
};
// The problems of a completed result of a run of `kind` under `schema` (empty = it may be stored).
std::vector<ResultProblem> check_result(const ResultSchema& schema, const nlohmann::json& result, RunKind kind);
// "dynamic_strength_MPa: expected a finite number of MPa >= 0, got string \"NaN\"; ..." (for logs).
std::string describe(const std::vector<ResultProblem>& problems);

}  // namespace shpb::runner
