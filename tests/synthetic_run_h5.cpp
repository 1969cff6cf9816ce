// tests/synthetic_run_h5: see synthetic_run_h5.hpp.
#include "tests/synthetic_run_h5.hpp"

#include <hdf5.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "solver/io/result_keys.hpp"

namespace shpb::testing {

namespace L = shpb::solver::run_layout;

using nlohmann::json;

namespace {

void write(hid_t file, const std::string& name, const std::vector<double>& v, hsize_t cols = 1) {
  hid_t lcpl = H5Pcreate(H5P_LINK_CREATE);
  H5Pset_create_intermediate_group(lcpl, 1);
  hsize_t dims[2] = {v.size() / cols, cols};
  hid_t space = H5Screate_simple(cols == 1 ? 1 : 2, dims, nullptr);
  hid_t set = H5Dcreate2(file, name.c_str(), H5T_IEEE_F64LE, space, lcpl, H5P_DEFAULT, H5P_DEFAULT);
  if (set < 0) throw std::runtime_error("synthetic run.h5: cannot create " + name);
  if (!v.empty()) H5Dwrite(set, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Dclose(set);
  H5Sclose(space);
  H5Pclose(lcpl);
}

void attr(hid_t file, const char* name, const std::string& value) {
  hid_t type = H5Tcopy(H5T_C_S1);
  H5Tset_size(type, value.size() + 1);
  hid_t space = H5Screate(H5S_SCALAR);
  hid_t a = H5Acreate2(file, name, type, space, H5P_DEFAULT, H5P_DEFAULT);
  H5Awrite(a, type, value.c_str());
  H5Aclose(a);
  H5Sclose(space);
  H5Tclose(type);
}

void number_attr(hid_t file, const char* name, double value) {
  hid_t space = H5Screate(H5S_SCALAR);
  hid_t a = H5Acreate2(file, name, H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT);
  H5Awrite(a, H5T_NATIVE_DOUBLE, &value);
  H5Aclose(a);
  H5Sclose(space);
}

// Trapezoid of height 1 from t0: rise 100 us, plateau 60 us, fall 80 us.
double trapezoid(double t, double t0) {
  const double u = (t - t0) * 1e6;
  if (u <= 0 || u >= 240) return 0;
  if (u < 100) return u / 100;
  if (u < 160) return 1;
  return (240 - u) / 80;
}

// Linear rise from 400 to 450 us, fall to 0 at 480 us.
double loading(double t) {
  const double u = t * 1e6;
  if (u <= 400 || u >= 480) return 0;
  return u < 450 ? (u - 400) / 50 : (480 - u) / 30;
}

}  // namespace

json write_synthetic_run_h5(const std::filesystem::path& path, const SyntheticRun& run) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  if (f < 0) throw std::runtime_error("synthetic run.h5: cannot create " + path.string());
  const bool shpb = run.scene_type.rfind("shpb_", 0) == 0;
  json result = shpb ? json{{shpb::solver::result_keys::kDynamicStrength, run.peak_MPa},
                            {"peak_time_us", 450.0},
                            {"tau_prime_us", 49.0},
                            {"fit_window_us", {415.0, 435.0}},
                            {"equilibrium_error", 0.08},
                            {"equilibrium_ok", true}}
                     : json{{shpb::solver::result_keys::kPeakStress, run.peak_MPa},
                            {"E_GPa", run.peak_MPa / 3e-3 / 1e3},
                            {"nu", 0.2}};
  result["type"] = run.scene_type;
  int shear = 0;
  for (int i = 0; i < run.cracks; ++i) shear += i % 10 == 9;
  result["bonds_broken_tension"] = run.cracks - shear;
  result["bonds_broken_shear"] = shear;
  if (run.result.is_object()) result.merge_patch(run.result);
  json scene = run.scene;
  if (!scene.contains("type")) scene["type"] = run.scene_type;
  result["scene"] = scene;
  if (run.layout_version) number_attr(f, L::kLayoutVersionAttr, *run.layout_version);
  attr(f, L::kSolverVersionAttr, "synthetic");
  attr(f, L::kSceneTypeAttr, run.scene_type);
  attr(f, L::kSceneAttr, scene.dump());
  attr(f, L::kResultAttr, result.dump());

  std::vector<double> ct, cp, cm;
  for (int i = 0; i < run.cracks; ++i) {
    const double a = 2 * M_PI * i / std::max(1, run.cracks);
    ct.push_back((420 + 40.0 * i / std::max(1, run.cracks)) * 1e-6);
    cp.insert(cp.end(), {4e-3 * std::cos(a), 4e-3 * std::sin(a), 1e-3 * std::sin(3 * a)});
    cm.push_back(i % 10 == 9 ? 2 : 1);
  }
  write(f, L::kCracksTime, ct);
  write(f, L::kCracksPosition, cp, 3);
  write(f, L::kCracksMode, cm);

  std::vector<double> t;
  for (int i = 0; i <= 1600; ++i) t.push_back(i * 0.5e-6);
  const auto signal = [&](auto fn) {
    std::vector<double> v;
    for (double x : t) v.push_back(fn(x));
    return v;
  };
  if (shpb) {
    write(f, L::kGaugesTime, t);
    write(f, L::kGaugesIncidentStrain,
          signal([](double x) { return -5e-4 * trapezoid(x, 100e-6) + 4e-4 * trapezoid(x, 470e-6); }));
    write(f, L::kGaugesTransmissionStrain, signal([](double x) { return -5e-5 * loading(x - 120e-6); }));
    write(f, L::kGaugesFaceAForce, signal([](double x) { return 2.2e4 * loading(x); }));
    write(f, L::kGaugesFaceBForce, signal([](double x) { return 2e4 * loading(x); }));
    for (const char* w : {"incident", "reflected", "transmitted"}) {
      const std::string g = std::string("/waves/") + w;
      write(f, g + "/time", t);
      const double sign = std::string(w) == "reflected" ? 0.8 : -1;
      write(f, g + "/strain", signal([&](double x) {
              return std::string(w) == "transmitted" ? -5e-5 * loading(x) : sign * 5e-4 * trapezoid(x, 290e-6);
            }));
    }
    write(f, L::kFaceATime, t);
    write(f, L::kFaceAForce, signal([](double x) { return 2.2e4 * loading(x); }));
    write(f, L::kFaceBTime, t);
    write(f, L::kFaceBForce, signal([](double x) { return 2e4 * loading(x); }));
    write(f, L::kSpecimenTime, t);
    write(f, L::kSpecimenStress, signal([&](double x) { return run.peak_MPa * 1e6 * loading(x); }));
  } else {
    std::vector<double> strain, stress, lateral, force, disp;
    for (int i = 0; i <= 400; ++i) {
      const double e = i * 1e-5;  // to 4e-3; peak at 3e-3
      const double s = e <= 3e-3 ? run.peak_MPa * 1e6 * e / 3e-3 : run.peak_MPa * 1e6 * (1 - (e - 3e-3) / 2e-3);
      strain.push_back(e), stress.push_back(s), lateral.push_back(e <= 3e-3 ? 0.2 * e : 0.2 * 3e-3 + 2 * (e - 3e-3));
      force.push_back(s * 1.27e-4), disp.push_back(e * 12.7e-3);
    }
    write(f, L::kCurveTime, std::vector<double>(strain.size(), 0.0));
    write(f, L::kCurveStrain, strain);
    write(f, L::kCurveStress, stress);
    write(f, L::kCurveLateralStrain, lateral);
    write(f, L::kCurveForce, force);
    write(f, L::kCurveDisplacement, disp);
  }
  H5Fclose(f);
  return result;
}

void write_hostile_run_h5(const std::filesystem::path& path, Hostile what) {
  SyntheticRun run;
  if (what == Hostile::result_types) run.result = {{"equilibrium_ok", "yes"}};
  if (what == Hostile::cracks_over_count) run.result = {{"bonds_broken_tension", 3}, {"bonds_broken_shear", 0}};
  write_synthetic_run_h5(path, run);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  if (f < 0) throw std::runtime_error("hostile run.h5: cannot reopen " + path.string());
  const auto replace = [&](const char* name, hid_t type, hsize_t rows, hid_t dcpl, const void* data) {
    H5Ldelete(f, name, H5P_DEFAULT);
    hsize_t dims[1] = {rows};
    hid_t space = H5Screate_simple(1, dims, nullptr);
    hid_t set = H5Dcreate2(f, name, type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
    if (set < 0) throw std::runtime_error(std::string("hostile run.h5: cannot create ") + name);
    if (data) H5Dwrite(set, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
    H5Dclose(set);
    H5Sclose(space);
  };
  const hsize_t n = 1601;  // the synthetic signals' rows
  switch (what) {
    case Hostile::huge_contiguous:
      replace("/specimen/stress", H5T_IEEE_F64LE, hsize_t(1) << 33, H5P_DEFAULT, nullptr);
      break;
    case Hostile::huge_chunked:
    case Hostile::unstored: {
      hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
      hsize_t chunk[1] = {1024};
      H5Pset_chunk(dcpl, 1, chunk);
      replace("/specimen/stress", H5T_IEEE_F64LE, hsize_t(1) << (what == Hostile::unstored ? 20 : 33), dcpl, nullptr);
      H5Pclose(dcpl);
      break;
    }
    case Hostile::nan_sample: {
      std::vector<double> v(n, 1e6);
      v[700] = NAN;
      replace("/specimen/stress", H5T_NATIVE_DOUBLE, n, H5P_DEFAULT, v.data());
      break;
    }
    case Hostile::string_dataset: {
      hid_t type = H5Tcopy(H5T_C_S1);
      H5Tset_size(type, 8);
      const std::string data(n * 8, 'a');
      replace("/gauges/time", type, n, H5P_DEFAULT, data.data());
      H5Tclose(type);
      break;
    }
    case Hostile::int_dataset: {
      std::vector<int> v(n, 1000);
      replace("/faces/b/force", H5T_NATIVE_INT, n, H5P_DEFAULT, v.data());
      break;
    }
    case Hostile::short_group: {
      std::vector<double> v(n - 1, 1000.0);
      replace("/faces/b/force", H5T_NATIVE_DOUBLE, n - 1, H5P_DEFAULT, v.data());
      break;
    }
    case Hostile::bad_mode: {
      std::vector<double> v(40, 1.0);
      v[5] = 7;
      replace("/cracks/mode", H5T_NATIVE_DOUBLE, 40, H5P_DEFAULT, v.data());
      break;
    }
    case Hostile::cracks_over_count:
    case Hostile::result_types:
      break;
  }
  H5Fclose(f);
}

}  // namespace shpb::testing
