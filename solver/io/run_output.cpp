// Writers of result.json and run.h5 (see run_output.hpp).
#include "solver/io/run_output.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <variant>
#include <stdexcept>

#include "solver/io/h5_file.hpp"
#include "solver/io/result_keys.hpp"
#include "solver/io/run_layout.hpp"
#include "solver/version.hpp"

namespace shpb::solver {

using nlohmann::json;

namespace {

json value_json(const ResultValue& v) {
  return std::visit(
      [](const auto& x) {
        if constexpr (std::is_same_v<std::decay_t<decltype(x)>, std::monostate>) return json(nullptr);
        else return json(x);
      },
      v);
}

}  // namespace

json alternation_json(const PassAlternation& a, const StepProfile& p) {
  json j = {{"knob", knob_name(a.knob)},
            {"values", {a.values[0], a.values[1]}},
            {"every", a.every},
            {"passes", {p.alternate_passes[0], p.alternate_passes[1]}},
            {"seconds", {p.alternate_s[0], p.alternate_s[1]}},
            {"ratio", nullptr}};
  if (p.alternate_passes[0] > 0 && p.alternate_passes[1] > 0 && p.alternate_s[0] > 0.0)
    j["ratio"] = (p.alternate_s[1] / static_cast<double>(p.alternate_passes[1])) /
                 (p.alternate_s[0] / static_cast<double>(p.alternate_passes[0]));
  return j;
}

json result_json(const RunRecord& rec, const json& scene, double static_strength_Pa) {
  const Scene& s = rec.scene;
  json r;
  r["scene"] = scene;
  r["type"] = s.kind->name;
  r["solver_version"] = kSolverVersion;
  r["particles"] = rec.packing.particles;
  r["contacts"] = rec.contacts;
  r["bonds"] = rec.bonds;
  r["bonds_broken_tension"] = rec.broken_tension;
  r["bonds_broken_shear"] = rec.broken_shear;
  r["steps"] = rec.steps;
  r["dt_s"] = rec.dt.chosen_s;
  r["dt_critical_s"] = rec.dt.critical_s;
  r["dt_limited_by"] = rec.dt.limited_by;
  r["dt_margin"] = rec.dt.margin;
  r[result_keys::kWallTime] = rec.wall_s;
  r[result_keys::kEnergyError] = rec.energy_error;
  r["exponent_bounded"] = rec.exponent_bounded;
  r["particles_lost"] = rec.particles_lost;
  r["packing"] = {
      {"porosity", rec.packing.porosity},         {"coordination", rec.packing.coordination},
      {"radius_scale", rec.packing.radius_scale}, {"genesis_pressure_reached_GPa", rec.packing.pressure / 1e9},
      {"packing_s", rec.packing.wall_s},          {"seed", rec.packing.seed}};
  const auto& prof = rec.profile;
  r["profile_s"] = {{"integrate", prof.integrate},
                    {"neighbours", prof.neighbours},
                    {"contacts", prof.contacts},
                    {"walls", prof.walls},
                    {"bars", prof.coupled}};
  if (rec.alternate.knob != PassAlternation::Knob::none) r["alternate"] = alternation_json(rec.alternate, prof);
  for (const ResultField& f : rec.fields) r[f.name] = value_json(f.value);
  if (*s.kind->static_reference && std::isfinite(static_strength_Pa) && static_strength_Pa > 0.0) {
    r[result_keys::kStaticStrength] = static_strength_Pa / 1e6;
    r[result_keys::kDif] = rec.strength / static_strength_Pa;
  }
  // No NaN or infinity reaches a table or a file.
  std::function<void(const json&, const std::string&)> check = [&](const json& v, const std::string& path) {
    if (v.is_number_float() && !std::isfinite(v.get<double>()))
      throw NumericalError("result field " + path + " is not finite");
    if (v.is_object())
      for (const auto& [k, x] : v.items()) check(x, path + "/" + k);
    if (v.is_array())
      for (std::size_t i = 0; i < v.size(); ++i) check(v[i], path + "/" + std::to_string(i));
  };
  check(r, "");
  return r;
}

void write_run_h5(const RunRecord& rec, const json& result, const std::filesystem::path& path) {
  const std::filesystem::path tmp = path.string() + ".tmp";
  {
    auto f = h5::File::create(tmp.string());
    namespace L = run_layout;
    f.attr("/", L::kLayoutVersionAttr, L::kLayoutVersion);
    f.attr("/", L::kSolverVersionAttr, kSolverVersion);
    f.attr("/", L::kSceneTypeAttr, rec.scene.kind->name);
    f.attr("/", L::kSceneAttr, result.at("scene").dump());
    f.attr("/", L::kResultAttr, result.dump());

    std::vector<double> t, pos, mode;
    for (const auto& e : rec.cracks) {
      t.push_back(e.time);
      pos.insert(pos.end(), {e.position.x(), e.position.y(), e.position.z()});
      mode.push_back(static_cast<double>(e.mode));
    }
    f.group(L::kCracks);
    f.write(L::kCracksTime, t);
    f.attr(L::kCracksTime, "units", "s");
    f.write(L::kCracksPosition, pos, 3);
    f.attr(L::kCracksPosition, "units", "m");
    f.write(L::kCracksMode, mode);
    f.attr(L::kCracksMode, "units", "1 = tension, 2 = shear");

    for (const Dataset& d : rec.datasets) {
      f.write(d.path, d.values, d.columns);
      f.attr(d.path, "units", d.units);
    }
    for (std::size_t k = 0; k < rec.snapshots.size(); ++k) {
      char name[32];
      std::snprintf(name, sizeof name, L::kSnapshotFormat, k);
      const Snapshot& s = rec.snapshots[k];
      const std::string g = name;
      f.write(g + "/x", s.x, 3);
      f.write(g + "/v", s.v, 3);
      f.write(g + "/radius", s.radius);
      f.write(g + "/broken", s.broken, 3);
      f.attr(g, "time", s.time);
    }
  }
  std::filesystem::rename(tmp, path);
}

void write_xdmf(const RunRecord& rec, const std::filesystem::path& h5_path, const std::filesystem::path& xdmf_path) {
  std::ofstream out(xdmf_path);
  if (!out) throw std::runtime_error("cannot write " + xdmf_path.string());
  const std::string h5 = h5_path.filename().string();
  out << "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n <Domain>\n"
      << "  <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (std::size_t k = 0; k < rec.snapshots.size(); ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "/snapshots/%06zu", k);
    const std::size_t n = rec.snapshots[k].radius.size();
    out << "   <Grid Name=\"step" << k << "\" GridType=\"Uniform\">\n"
        << "    <Time Value=\"" << rec.snapshots[k].time << "\"/>\n"
        << "    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << n << "\"/>\n"
        << "    <Geometry GeometryType=\"XYZ\"><DataItem Dimensions=\"" << n
        << " 3\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << h5 << ":" << name
        << "/x</DataItem></Geometry>\n"
        << "    <Attribute Name=\"radius\" AttributeType=\"Scalar\" Center=\"Node\"><DataItem Dimensions=\"" << n
        << "\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << h5 << ":" << name
        << "/radius</DataItem></Attribute>\n"
        << "    <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\"><DataItem Dimensions=\"" << n
        << " 3\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << h5 << ":" << name
        << "/v</DataItem></Attribute>\n"
        << "   </Grid>\n";
  }
  out << "  </Grid>\n </Domain>\n</Xdmf>\n";
}

}  // namespace shpb::solver
