// runner/result_schema: see result_schema.hpp.
#include "runner/result_schema.hpp"

namespace shpb::runner {

std::vector<std::string> check_result_schema(const ResultSchema& s) {
  struct Slot {
    const char* name;
    const ResultField& field;
    const char* unit;
  };
  const Slot slots[] = {{"dynamic_strength", s.dynamic_strength, "MPa"}, {"static_strength", s.static_strength, "MPa"},
                        {"strain_rate_1", s.strain_rate_1, "1/s"},       {"strain_rate_2", s.strain_rate_2, "1/s"},
                        {"strain_rate_3", s.strain_rate_3, "1/s"},       {"loading_rate", s.loading_rate, "GPa/s"},
                        {"equilibrium_error", s.equilibrium_error, "1"}, {"equilibrium_ok", s.equilibrium_ok, "bool"},
                        {"wall_time", s.wall_time, "s"},                 {"energy_error", s.energy_error, "1"}};
  // The lower-bound slots are optional: a solver that does not report them leaves their key empty.
  const Slot optional[] = {{"dif_lower_bound", s.dif_lower_bound, "bool"}, {"dif_bound_reason", s.dif_bound_reason, "text"}};
  std::vector<std::string> errors;
  for (const auto& slot : slots) {
    if (slot.field.key.empty()) errors.push_back(std::string(slot.name) + ": no result key");
    if (slot.field.unit != slot.unit)
      errors.push_back(std::string(slot.name) + ": unit is '" + slot.field.unit + "', the store keeps " + slot.unit);
  }
  for (const auto& slot : optional)
    if (!slot.field.key.empty() && slot.field.unit != slot.unit)
      errors.push_back(std::string(slot.name) + ": unit is '" + slot.field.unit + "', the store keeps " + slot.unit);
  return errors;
}

}  // namespace shpb::runner
