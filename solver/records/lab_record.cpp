// Converting, separating and writing a measured SHPB record (lab_record.hpp); the description and
// the text reader are in record_reader.cpp.
#include "solver/records/lab_record.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <numbers>
#include <sstream>

#include "solver/dem/packing.hpp"
#include "solver/fnv1a.hpp"
#include "solver/input_file.hpp"
#include "solver/records/dispersion.hpp"
#include "solver/records/two_gauge.hpp"
#include "solver/scenes/scene.hpp"
#include "solver/scenes/kind_names.hpp"

namespace shpb::solver::records {

using nlohmann::json;

namespace {

using detail::fail;
using detail::num;

bool blank(const std::string& s) { return s.find_first_not_of(" \r\t") == std::string::npos; }

}  // namespace

namespace {

double mean_of(const std::vector<double>& v, std::size_t a, std::size_t b) {
  double s = 0.0;
  for (std::size_t i = a; i < b; ++i) s += v[i];
  return s / static_cast<double>(b - a);
}

double median_of(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// A station's channels in strain (tension > 0), each without its baseline over samples [0, nb).
struct StationSignal {
  std::vector<double> strain;
  std::vector<ChannelInfo> info;
};

StationSignal station_strain(const RecordTable& t, const GaugeStation& g, bool compression_positive, std::size_t nb,
                             const std::string& bar) {
  StationSignal out;
  out.strain.assign(t.time_s.size(), 0.0);
  const double sign = compression_positive ? -1.0 : 1.0;
  for (const std::string& name : g.columns) {
    const std::vector<double>& raw = t.column(name);
    ChannelInfo info;
    info.column = name;
    info.bar = bar;
    info.distance_m = g.distance_m;
    info.baseline = mean_of(raw, 0, nb);
    info.baseline_strain = sign * g.strain_per_volt * info.baseline;
    double ss = 0.0;
    for (std::size_t i = 0; i < raw.size(); ++i) {
      const double e = sign * g.strain_per_volt * (raw[i] - info.baseline);
      out.strain[i] += e / static_cast<double>(g.columns.size());
      if (i < nb) ss += e * e;
    }
    info.noise_strain = std::sqrt(ss / static_cast<double>(nb));
    out.info.push_back(info);
  }
  return out;
}

}  // namespace

namespace {

// The robust standard deviation (1.4826 x the median absolute deviation) of v[a, b).
double robust_sigma(const std::vector<double>& v, std::size_t a, std::size_t b) {
  std::vector<double> x(v.begin() + static_cast<long>(a), v.begin() + static_cast<long>(b));
  const double m = median_of(x);
  for (double& e : x) e = std::abs(e - m);
  return 1.4826 * median_of(x);
}

// Where a pulse of sign `sign` (-1 compressive) leaves the pre-trigger: walking back from `from`
// (a sample well up the rise) along the mean of `m` samples until it is within 4 noise of `base`.
std::size_t walk_back(const std::vector<double>& s, std::size_t from, double base, double sigma, std::size_t m,
                      double sign) {
  const double threshold = 4.0 * sigma / std::sqrt(static_cast<double>(m));
  std::size_t k = from;
  while (k >= m) {
    double mean = 0.0;
    for (std::size_t i = k + 1 - m; i <= k; ++i) mean += s[i];
    mean /= static_cast<double>(m);
    if (sign * (mean - base) <= threshold) break;
    --k;
  }
  return k;
}

// The first sample after `from` where sign * s falls to `level` or below and stays there for the
// next two samples (a one-sample spike is no fall), interpolated; NaN if it does not before `to`.
double fall_time(const Signal& s, std::size_t from, std::size_t to, double level, double sign) {
  for (std::size_t i = from + 1; i < to && i < s.size(); ++i)
    if (sign * s.values[i] <= level && (i + 1 >= s.size() || sign * s.values[i + 1] <= level) &&
        (i + 2 >= s.size() || sign * s.values[i + 2] <= level)) {
      const double a0 = sign * s.values[i - 1], a1 = sign * s.values[i];
      return s.time(i - 1) + (a0 > a1 ? (a0 - level) / (a0 - a1) : 0.0) * s.dt_s;
    }
  return std::numeric_limits<double>::quiet_NaN();
}

// The last upward crossing of `level` by sign * s before sample `peak`, interpolated.
double rise_time(const Signal& s, std::size_t peak, double level, double sign) {
  for (std::size_t i = peak; i-- > 0;)
    if (sign * s.values[i] <= level) {
      const double a0 = sign * s.values[i], a1 = sign * s.values[i + 1];
      return s.time(i) + (a1 > a0 ? (level - a0) / (a1 - a0) : 0.0) * s.dt_s;
    }
  return s.t0_s;
}

// The front by back-extrapolation: the least-squares line through the rise's samples between 40 %
// and 80 % of the peak (the main rise, above a shaped pulse's toe), extended to zero strain.
double extrapolated_front(const Signal& s, std::size_t peak, double sign) {
  const double amplitude = sign * s.values[peak];
  const double ta = rise_time(s, peak, 0.4 * amplitude, sign), tb = rise_time(s, peak, 0.8 * amplitude, sign);
  double n = 0, st = 0, sy = 0;
  std::vector<std::pair<double, double>> points;
  for (std::size_t i = 0; i <= peak; ++i)
    if (s.time(i) >= ta && s.time(i) <= tb) points.emplace_back(s.time(i), sign * s.values[i]);
  if (points.size() < 3) return ta - 0.4 * (tb - ta) / 0.4;  // two points: the line through the crossings
  for (const auto& [t, y] : points) {
    n += 1;
    st += t;
    sy += y;
  }
  st /= n;
  sy /= n;
  double num = 0, den = 0;
  for (const auto& [t, y] : points) {
    num += (t - st) * (y - sy);
    den += (t - st) * (t - st);
  }
  const double slope = num / den;
  return slope > 0 ? st - sy / slope : ta;
}

std::string pointer_of_gain(const RecordDescription& d) {
  return d.volts ? "/channels/gain (or the station's gain)" : "/channels/unit";
}

}  // namespace

ImportedRecord import_record(const RecordTable& t, const RecordDescription& d) {
  ImportedRecord r;
  const std::size_t n = t.time_s.size();
  const double dt = (t.time_s.back() - t.time_s.front()) / static_cast<double>(n - 1);
  const double t0 = t.time_s.front();
  const double t_end = t.time_s.back();
  const double c = d.bars.wave_speed();
  const GaugeStation& gi = d.incident.front();
  const GaugeStation& gt = d.transmission.front();
  const double travel = 2.0 * gi.distance_m / c;  // incident toe -> reflected toe at the gauge
  const auto us = [](double s) { return num(s * 1e6) + " us"; };

  // 1. A rough look: offsets from the first 5 % of the record (assumed quiet: a lab's pre-trigger),
  // the pulse's size and where it passes half its size.
  const std::size_t n5 = std::max<std::size_t>(20, n / 20);
  StationSignal rough = station_strain(t, gi, d.compression_positive, n5, "incident");
  const double b0 = median_of(std::vector<double>(rough.strain.begin(), rough.strain.begin() + static_cast<long>(n5)));
  // Sizes held over three samples (the least of each three in a row): a one-sample spike is no pulse.
  const auto held = [&](std::size_t i) {
    const std::size_t a = i > 0 ? i - 1 : i, b = i + 1 < n ? i + 1 : i;
    return std::min({std::abs(rough.strain[a] - b0), std::abs(rough.strain[i] - b0), std::abs(rough.strain[b] - b0)});
  };
  double big = 0.0;
  for (std::size_t i = 0; i < n; ++i) big = std::max(big, held(i));
  if (!(big > 0.0)) fail("record: the incident channel is flat: no pulse");
  std::size_t i50 = 0;
  while (i50 < n && held(i50) < 0.5 * big) ++i50;
  const double sign = rough.strain[i50] - b0 < 0 ? -1.0 : 1.0;  // the first large excursion's sign
  // 2. The toe's start: the walk back from half the pulse's size to where the signal is within the
  // pre-trigger's noise (a mean over 2 us, against 4 robust standard deviations of that mean).
  const double sigma0 = std::max(robust_sigma(rough.strain, 0, std::min(n5, i50)), 1e-12 * big);
  const std::size_t m = std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(2e-6 / dt)));
  const std::size_t toe = walk_back(rough.strain, i50, b0, sigma0, m, sign);
  // 3. The baseline and the noise: the quiet pre-trigger only, ending 5 us, the averaging span and
  // half the time from the toe's start to half the pulse's size before the toe's start (the part of
  // a slow toe that lies within the noise).
  const auto guard = static_cast<std::size_t>(std::ceil(5e-6 / dt)) + m + (i50 - toe) / 2;
  const std::size_t nb = toe > guard ? toe - guard : 0;
  if (nb < 20)
    fail("record: " + std::to_string(nb) + " quiet samples before the incident pulse's toe at " + us(t.time_s[toe]) +
         ": expected at least 20 to measure the baseline offsets and the noise (record a longer pre-trigger)");
  r.baseline_end_s = t.time_s[nb];

  StationSignal inc = station_strain(t, gi, d.compression_positive, nb, "incident");
  StationSignal tr = station_strain(t, gt, d.compression_positive, nb, "transmission");
  for (auto* st : {&inc, &tr}) r.channels.insert(r.channels.end(), st->info.begin(), st->info.end());
  r.incident_gauge = Signal{t0, dt, inc.strain};
  r.transmission_gauge = Signal{t0, dt, tr.strain};
  // The station's own noise: the pair mean's RMS over the pre-trigger.
  double ss = 0.0;
  for (std::size_t i = 0; i < nb; ++i) ss += inc.strain[i] * inc.strain[i];
  const double noise = std::sqrt(ss / static_cast<double>(nb));
  r.noise_microstrain = noise * 1e6;
  r.toe_start_s = t.time_s[toe];

  // 4. The bar strains against the bar's limit (a wrong gain or unit makes them implausible).
  const double limit = d.max_bar_strain > 0  ? d.max_bar_strain
                       : d.bars.yield_Pa > 0 ? d.bars.yield_Pa / d.bars.modulus_Pa
                                             : kDefaultMaxBarStrain;
  const std::string limit_name = d.max_bar_strain > 0 ? "/analysis/max_bar_strain"
                                 : d.bars.yield_Pa > 0
                                     ? "/bars/yield_MPa " + num(d.bars.yield_Pa / 1e6) + " MPa / /bars/modulus_GPa"
                                     : "the default for bars without /bars/yield_MPa";
  // The strain held over three samples (the least |strain| of each three in a row), so that a
  // single-sample spike is not taken for a pulse.
  for (const auto* st : {&inc, &tr}) {
    std::size_t at = 0;
    double worst = 0.0;
    for (std::size_t i = 1; i + 1 < n; ++i) {
      const double kept = std::min({std::abs(st->strain[i - 1]), std::abs(st->strain[i]), std::abs(st->strain[i + 1])});
      if (kept > worst) {
        worst = kept;
        at = i;
      }
    }
    r.peak_bar_strain = std::max(r.peak_bar_strain, worst);
    if (worst > limit)
      fail("record: the " + st->info.front().bar + " bar's strain reaches " + num(worst * 100) + " % (" +
           num(worst * 1e6) + " microstrain) at " + us(t.time_s[at]) + ", above " + num(limit * 100) + " % (" +
           limit_name + "): an elastic bar cannot carry it; check " + pointer_of_gain(d) +
           ", or state the bars' limit in /bars/yield_MPa or /analysis/max_bar_strain");
  }

  // 5. The incident peak within the time the incident wave has the gauge to itself.
  const auto window = static_cast<std::size_t>(travel / dt);
  const std::size_t last = std::min(n - 1, toe + window);
  // (The sample whose |strain| is held longest at the top: the largest least-of-three, then the
  // largest of those three, so that a one-sample spike is not the peak.)
  std::size_t ip = toe;
  double top = -1.0;
  for (std::size_t i = std::max<std::size_t>(toe, 1); i <= last && i + 1 < n; ++i) {
    const double kept = std::min({std::abs(inc.strain[i - 1]), std::abs(inc.strain[i]), std::abs(inc.strain[i + 1])});
    if (kept > top) {
      top = kept;
      ip = i;
    }
  }
  for (std::size_t i : {ip - 1, ip + 1})
    if (i < n && std::abs(inc.strain[i]) > std::abs(inc.strain[ip])) ip = i;
  const double peak = inc.strain[ip];
  if (peak > 0.0)
    fail(std::string("record: the incident pulse is tensile (peak ") + num(peak * 1e6) + " microstrain at " +
         us(t.time_s[ip]) + ") in a " + d.specimen.type +
         " test driven by a compressive pulse: bar strains are tension > 0 here; "
         "for channels that read compression as positive set /channels/compression_positive true" +
         (d.compression_positive ? " (it is true: the channels read tension as positive, so set it false)" : ""));
  const double level = std::max(d.front_fraction * std::abs(peak), 5.0 * noise);
  r.front_s = extrapolated_front(r.incident_gauge, ip, -1.0);
  r.reflected_arrival_s = r.toe_start_s + travel;

  // 6. The end of the incident pulse: where it falls below `level` after its peak, found on the pulse
  // itself; a time-window separation needs it before the reflected wave's toe arrives.
  r.end_s = fall_time(r.incident_gauge, ip, n, level, -1.0);
  const bool overlaps = !std::isfinite(r.end_s) || r.end_s > r.reflected_arrival_s - 3e-6;

  // 7. The transmitted pulse, on its own clock: from its toe to its fall below its own level, before
  // the free end's reflection returns to the transmission gauge 2 (L_t - L_tg) / c after the toe.
  const double back_t = 2.0 * (d.bars.transmission_length_m - gt.distance_m) / c;
  const double expected_tr = r.toe_start_s + (gi.distance_m + gt.distance_m) / c;
  const std::size_t ta_i = static_cast<std::size_t>(std::clamp((expected_tr - 20e-6 - t0) / dt, 0.0, double(n - 1)));
  const std::size_t tb_i = static_cast<std::size_t>(std::clamp((expected_tr + back_t - t0) / dt, 0.0, double(n - 1)));
  std::size_t tp = ta_i;
  for (std::size_t i = ta_i; i <= tb_i; ++i)
    if (-tr.strain[i] > -tr.strain[tp]) tp = i;
  double tr_duration = 0.0;
  r.transmitted_start_s = r.transmitted_end_s = std::numeric_limits<double>::quiet_NaN();
  if (-tr.strain[tp] > 5.0 * noise) {
    const double tr_level = std::max(d.front_fraction * -tr.strain[tp], 5.0 * noise);
    r.transmitted_start_s = rise_time(r.transmission_gauge, tp, tr_level, -1.0);
    r.transmitted_reflection_s = r.transmitted_start_s + back_t;
    const auto stop = static_cast<std::size_t>(std::clamp((r.transmitted_reflection_s - t0) / dt, 0.0, double(n)));
    r.transmitted_end_s = fall_time(r.transmission_gauge, tp, stop, tr_level, -1.0);
    tr_duration =
        (std::isfinite(r.transmitted_end_s) ? r.transmitted_end_s : r.transmitted_reflection_s) - r.transmitted_start_s;
  }

  const double lead = std::min(10e-6, r.toe_start_s - t0 - 20 * dt);
  const double wi = gi.distance_m / c;
  if (!overlaps) {
    r.separation = "time_window";
    r.pulse_duration_s = r.end_s - r.toe_start_s;
    r.split_s = 0.5 * (r.end_s + r.reflected_arrival_s);
    const IncidentGaugeParts parts = split_incident_gauge(r.incident_gauge, r.split_s);
    r.incident_part = parts.incident;
    r.reflected_part = parts.reflected;
  } else if (d.incident.size() >= 2) {
    // Two stations on the incident bar: separate the up- and down-going waves (two_gauge.hpp). The
    // incident wave passes the farther station first, by their separation / c: a separation the
    // record does not show (a pair of gauges at one position declared as two stations, a wrong
    // distance) would make the separation invent waves.
    const GaugeStation& g2 = d.incident[1];
    StationSignal second = station_strain(t, g2, d.compression_positive, nb, "incident");
    r.channels.insert(r.channels.end(), second.info.begin(), second.info.end());
    const Signal s2{t0, dt, second.strain};
    std::size_t ip2 = toe > window ? toe - window : 0;
    for (std::size_t i = ip2; i <= last; ++i)
      if (second.strain[i] < second.strain[ip2]) ip2 = i;
    const double half1 = rise_time(r.incident_gauge, ip, 0.5 * std::abs(peak), -1.0);
    const double half2 = rise_time(s2, ip2, 0.5 * std::abs(second.strain[ip2]), -1.0);
    // Station 1's lag behind station 0, by the record and by the declared distances.
    const double measured = half2 - half1, declared = (gi.distance_m - g2.distance_m) / c;
    const auto rounded = [](double v, double step) { return num(std::round(v / step) * step + 0.0); };
    if (std::abs(measured - declared) > std::max({5e-6, 0.1 * std::abs(declared), 3 * dt}))
      fail("record: /gauges/incident/1/distance_mm: the incident wave reaches station 1 (" + num(g2.distance_m * 1e3) +
           " mm) " + rounded(measured * 1e6, 0.01) + " us after station 0 (" + num(gi.distance_m * 1e3) +
           " mm) by the record (its half-rise), where the declared distances give " + rounded(declared * 1e6, 0.01) +
           " us: the record puts the stations " + rounded(std::abs(measured) * c * 1e3, 0.1) +
           " mm apart (two gauges at one position are one station with two columns, /gauges/incident/0/columns)");
    const TwoGaugeWaves w = separate_two_gauges(r.incident_gauge, s2, gi.distance_m, g2.distance_m, c);
    r.incident_part = w.toward_specimen;
    r.reflected_part = w.away_from_specimen;
    r.separation = "two_gauge";
    r.split_s = std::numeric_limits<double>::quiet_NaN();
    r.end_s = fall_time(r.incident_part, ip, n, level, -1.0);
    // The reflected wave of the separated pulse must end inside the record.
    const double allowed = t_end - r.toe_start_s - travel;
    if (!std::isfinite(r.end_s) || r.end_s - r.toe_start_s > allowed)
      fail("record: /gauges/incident/1/distance_mm: the two-gauge separation gives an incident pulse " +
           (std::isfinite(r.end_s) ? "of " + us(r.end_s - r.toe_start_s) : std::string("that does not end")) +
           ", longer than the record allows (" + us(allowed) + " from its toe to the record's end less 2 L_g / c " +
           us(travel) + "): check the stations' distances");
    r.pulse_duration_s = r.end_s - r.toe_start_s;
  } else {
    const bool tr_ended = std::isfinite(r.transmitted_end_s);
    const double longest = std::max(tr_duration, std::isfinite(r.end_s) ? r.end_s - r.toe_start_s : 0.0);
    const double need = c * longest / 2.0;
    fail("record: the incident pulse at the gauge " + num(gi.distance_m * 1e3) +
         " mm from the specimen lasts longer than " + us(travel) +
         " (2 L_g / c): the reflected wave's toe returns at " + us(r.reflected_arrival_s) +
         (std::isfinite(r.end_s)
              ? ", before the pulse falls below " + num(level * 1e6) + " microstrain at " + us(r.end_s)
              : std::string(" and the pulse has not ended")) +
         (tr_duration > 0 ? std::string(" (the transmitted pulse lasts ") + (tr_ended ? "" : "at least ") +
                                us(tr_duration) + (tr_ended ? ")" : ", until the free end's reflection returns)")
                          : std::string()) +
         ". A gauge at least " + num(need * 1e3) +
         " mm from the specimen would separate them, or give a second "
         "incident-bar station (/gauges/incident/1) for the two-gauge separation");
  }
  r.pulse_start_s = r.toe_start_s - lead;

  // End reflections: the incident bar's loaded end returns the reflected wave to the gauge 2 (L - L_g) / c
  // after it passed; the transmission bar's free end the transmitted wave 2 (L_t - L_tg) / c after.
  const double back_i = 2.0 * (d.bars.incident_length_m - gi.distance_m) / c;
  if (back_i < r.pulse_duration_s)
    r.warnings.push_back("the reflection from the incident bar's far end reaches the incident gauge " +
                         num(back_i * 1e6) + " us after the reflected front, inside the " +
                         num(r.pulse_duration_s * 1e6) + " us pulse");
  if (back_t < r.pulse_duration_s)
    r.warnings.push_back("the reflection from the transmission bar's free end reaches the transmission gauge " +
                         num(back_t * 1e6) + " us after the transmitted front, inside the " +
                         num(r.pulse_duration_s * 1e6) + " us pulse");
  if (d.specimen.diameter_m > d.bars.diameter_m * (1 + 1e-9) && d.specimen.type == "compression")
    r.warnings.push_back("the specimen (" + num(d.specimen.diameter_m * 1e3) + " mm) is wider than the bars (" +
                         num(d.bars.diameter_m * 1e3) + " mm)");
  if (!d.bars.poisson_given && d.dispersion_correction)
    r.warnings.push_back(
        "the dispersion correction uses the bars' Poisson's ratio 0.3 (the default: no /bars/poisson)");

  // The resolution scale of scene.json: as given, else 1 if a run of the specimen fits the default
  // particle limit, else the least scale that fits (radii x scale: particles / scale^3).
  {
    const SpecimenSpec paper = paper_specimen();
    const double r0 = paper.radius_min, r1 = paper.radius_max;
    const double mean_r3 = (r1 * r1 * r1 * r1 - r0 * r0 * r0 * r0) / (4.0 * (r1 - r0));
    const double at_one = 0.25 * std::numbers::pi * d.specimen.diameter_m * d.specimen.diameter_m *
                          d.specimen.length_m / (4.0 / 3.0 * std::numbers::pi * mean_r3);
    const double particle_limit = CostLimits{}.particles;
    double scale = d.specimen.resolution_scale;
    if (!d.specimen.resolution_scale_given && at_one > particle_limit) {
      scale = std::ceil(100.0 * std::cbrt(at_one / (0.95 * particle_limit))) / 100.0;
      r.warnings.push_back("scene.json: the " + num(d.specimen.diameter_m * 1e3) + " x " +
                           num(d.specimen.length_m * 1e3) + " mm specimen would need about " + num(at_one) +
                           " particles at the paper's resolution, above "
                           "the run limit " +
                           num(particle_limit) + ": its /specimen/resolution_scale is " + num(scale) + " (about " +
                           num(at_one / (scale * scale * scale)) +
                           " particles; set /specimen/resolution_scale "
                           "or --resolution-scale for another)");
    }
    r.scene_resolution_scale = scale;
    r.scene_particles = at_one / (scale * scale * scale);
  }

  const GaugeLayout layout{gi.distance_m, gt.distance_m, c, c};
  if (d.dispersion_correction) {
    const DispersionModel model{c, d.bars.poisson, 0.5 * d.bars.diameter_m};
    r.faces = FaceStrains{propagate_dispersive(r.incident_part, +gi.distance_m, model),
                          propagate_dispersive(r.reflected_part, -gi.distance_m, model),
                          propagate_dispersive(r.transmission_gauge, -gt.distance_m, model)};
  } else {
    r.faces = shift_to_faces(r.incident_part, r.reflected_part, r.transmission_gauge, layout);
  }

  // The pulse for the scenes: the incident part from `lead` before the toe to `lead` after its end
  // (or to the reflected toe), compression > 0.
  const double stop = std::min(r.end_s + lead, r.toe_start_s + std::max(travel, r.pulse_duration_s) - dt);
  const auto count = static_cast<std::size_t>(std::floor((stop - r.pulse_start_s) / dt)) + 1;
  r.pulse_stress = Signal{0.0, dt, std::vector<double>(count)};
  // With the dispersion correction the pulse is the corrected incident wave at face a carried back to
  // the gauge at c0: the model's bars are 1D (non-dispersive), so its face then sees what the real
  // face saw. Without it, the gauge's own samples.
  for (std::size_t i = 0; i < count; ++i) {
    const double at = r.pulse_start_s + double(i) * dt;
    const double eps = d.dispersion_correction ? value_at(r.faces.incident, at + wi) : value_at(r.incident_part, at);
    r.pulse_stress.values[i] = -d.bars.modulus_Pa * eps;
  }
  return r;
}

nlohmann::json write_import(const ImportedRecord& r, const RecordDescription& d, const std::filesystem::path& dir,
                            const std::string& record_name) {
  std::filesystem::create_directories(dir);
  const double c = d.bars.wave_speed();
  const double wi = d.incident.front().distance_m / c;
  {
    std::ofstream out(dir / "incident_wave.csv");
    out << "time_us,stress_MPa\n" << std::setprecision(10);
    for (std::size_t i = 0; i < r.pulse_stress.size(); ++i)
      out << r.pulse_stress.time(i) * 1e6 << "," << r.pulse_stress.values[i] / 1e6 << "\n";
    if (!out) fail((dir / "incident_wave.csv").string() + ": cannot write");
  }
  // The face waves from the pulse's t = 0 at face a, for the pulse and as long again after it.
  const double origin = r.pulse_start_s + wi;
  const double dt = r.incident_gauge.dt_s;
  double span = 2.0 * r.pulse_stress.end_time() + 100e-6;
  for (const Signal* s : {&r.faces.reflected, &r.faces.transmitted}) span = std::min(span, s->end_time() - origin);
  const auto count = static_cast<std::size_t>(std::max(0.0, std::floor(span / dt))) + 1;
  {
    std::ofstream out(dir / "measured_waves.csv");
    out << "time_us,incident_strain,reflected_strain,transmitted_strain\n" << std::setprecision(10);
    for (std::size_t i = 0; i < count; ++i) {
      const double t = origin + double(i) * dt;
      out << double(i) * dt * 1e6 << "," << value_at(r.faces.incident, t) << "," << value_at(r.faces.reflected, t)
          << "," << value_at(r.faces.transmitted, t) << "\n";
    }
    if (!out) fail((dir / "measured_waves.csv").string() + ": cannot write");
  }
  json channels = json::array();
  for (const ChannelInfo& ch : r.channels)
    channels.push_back({{"column", ch.column},
                        {"bar", ch.bar},
                        {"distance_mm", ch.distance_m * 1e3},
                        {d.volts ? "baseline_V" : "baseline", ch.baseline},
                        {"baseline_microstrain", ch.baseline_strain * 1e6},
                        {"noise_microstrain", ch.noise_strain * 1e6}});
  const json bars = {{"modulus_GPa", d.bars.modulus_Pa / 1e9},
                     {"density_kg_m3", d.bars.density_kg_m3},
                     {"diameter_mm", d.bars.diameter_m * 1e3},
                     {"incident_length_mm", d.bars.incident_length_m * 1e3},
                     {"transmission_length_mm", d.bars.transmission_length_m * 1e3},
                     {"incident_gauge_mm", d.incident.front().distance_m * 1e3},
                     {"transmission_gauge_mm", d.transmission.front().distance_m * 1e3}};
  const auto time_or_null = [](double v) { return std::isfinite(v) ? json(v * 1e6) : json(nullptr); };
  const double back_i = 2.0 * (d.bars.incident_length_m - d.incident.front().distance_m) / c;
  json detection = {
      {"baseline_end_us", r.baseline_end_s * 1e6},
      {"noise_microstrain", r.noise_microstrain},
      {"toe_start_us", r.toe_start_s * 1e6},
      {"front_us", r.front_s * 1e6},
      {"front_method", "back-extrapolation of the rise over 40-80 % of the peak to zero strain"},
      {"end_us", time_or_null(r.end_s)},
      {"end_level_microstrain", std::max(d.front_fraction * std::abs(-peak_value(scaled(r.incident_part, -1.0))),
                                         5.0 * r.noise_microstrain * 1e-6) *
                                    1e6},
      {"reflected_arrival_us", r.reflected_arrival_s * 1e6},
      {"margin_to_reflected_us",
       r.separation == "time_window" ? json((r.reflected_arrival_s - r.end_s) * 1e6) : json(nullptr)},
      {"incident_far_end_return_us", (r.reflected_arrival_s + back_i) * 1e6},
      {"transmitted_start_us", time_or_null(r.transmitted_start_s)},
      {"transmitted_end_us", time_or_null(r.transmitted_end_s)},
      {"transmitted_free_end_return_us",
       time_or_null(std::isfinite(r.transmitted_start_s) ? r.transmitted_reflection_s : NAN)},
      {"margin_to_free_end_return_us", std::isfinite(r.transmitted_end_s)
                                           ? json((r.transmitted_reflection_s - r.transmitted_end_s) * 1e6)
                                           : json(nullptr)},
      {"peak_bar_strain", r.peak_bar_strain}};
  const AnalysisOptions& o = d.analysis;
  json summary = {{"format", "shpb-record 1"},
                  {"record", record_name},
                  {"samples", r.incident_gauge.size()},
                  {"sample_interval_us", dt * 1e6},
                  {"bars", bars},
                  {"bar_poisson", d.bars.poisson},
                  {"bar_poisson_source", d.bars.poisson_given ? "/bars/poisson" : "default 0.3 (no /bars/poisson)"},
                  {"bar_wave_speed_m_per_s", c},
                  {"specimen",
                   {{"type", d.specimen.type},
                    {"diameter_mm", d.specimen.diameter_m * 1e3},
                    {"length_mm", d.specimen.length_m * 1e3},
                    {"modulus_GPa", d.specimen.modulus_Pa / 1e9},
                    {"poisson", d.specimen.poisson}}},
                  {"channels", channels},
                  {"incident_front_us", r.front_s * 1e6},
                  {"pulse_start_us", r.pulse_start_s * 1e6},
                  {"pulse_lead_us", (r.toe_start_s - r.pulse_start_s) * 1e6},
                  {"pulse_duration_us", r.pulse_duration_s * 1e6},
                  {"detection", detection},
                  {"incident_peak_microstrain", -peak_value(scaled(r.incident_part, -1.0)) * 1e6},
                  {"separation", r.separation},
                  {"dispersion_correction", d.dispersion_correction},
                  {"scene_resolution_scale", r.scene_resolution_scale},
                  {"scene_particles_estimate", r.scene_particles},
                  {"analysis",
                   {{"definitions", o.definitions},
                    {"stress", o.stress},
                    {"strain_rate", o.strain_rate},
                    {"loading_rate", o.loading_rate},
                    {"rate_rise_from", o.rise_from},
                    {"rate_rise_to", o.rise_to}}},
                  {"incident_wave_file", "incident_wave.csv"},
                  {"measured_waves_file", "measured_waves.csv"},
                  {"warnings", r.warnings}};
  if (r.separation == "time_window") summary["split_us"] = r.split_s * 1e6;
  {
    std::ofstream out(dir / "record.json");
    out << summary.dump(2) << "\n";
    if (!out) fail((dir / "record.json").string() + ": cannot write");
  }
  json bars_block = bars;
  json specimen = {{"diameter_mm", d.specimen.diameter_m * 1e3},
                   {"thickness_mm", d.specimen.length_m * 1e3},
                   {"resolution_scale", r.scene_resolution_scale}};
  if (d.specimen.density_kg_m3 > 0) specimen["density_kg_m3"] = d.specimen.density_kg_m3;
  json scene = {{"type", d.specimen.type == "compression" ? kind_names::kShpbCompression : kind_names::kShpbBrazilian},
                {"specimen", specimen},
                {"contact", {{"rock_modulus_GPa", d.specimen.modulus_Pa / 1e9}, {"rock_poisson", d.specimen.poisson}}},
                {"wave", {{"record", std::filesystem::absolute(dir / "record.json").lexically_normal().string()}}},
                {"bars", bars_block}};
  {
    std::ofstream out(dir / "scene.json");
    out << scene.dump(2) << "\n";
    if (!out) fail((dir / "scene.json").string() + ": cannot write");
  }
  return summary;
}

namespace {

double get_number(const json& j, const char* key, const std::string& file) {
  if (!j.contains(key) || !j.at(key).is_number()) fail(file + ": missing number '" + key + "'");
  return j.at(key).get<double>();
}

}  // namespace

StoredRecord load_stored_record(const std::filesystem::path& record_json) {
  const std::string name = record_json.string();
  // Regular files under a size limit only (a FIFO or /dev/zero named as a record must not hang a run).
  std::string summary_text;
  try {
    summary_text = read_input_file(name, kMaxRecordBytes);
  } catch (const std::exception& e) {
    fail(std::string(e.what()) + " (expected the record.json of `shpb record import`)");
  }
  StoredRecord s;
  try {
    s.summary = json::parse(summary_text);
  } catch (const json::parse_error& e) {
    fail(name + ": invalid JSON: " + e.what());
  }
  const json& j = s.summary;
  if (!j.is_object() || j.value("format", "") != "shpb-record 1")
    fail(name + ": not a record summary (expected \"format\": \"shpb-record 1\", written by shpb record import)");
  try {
    const json& b = j.at("bars");
    s.bars.modulus_Pa = get_number(b, "modulus_GPa", name) * 1e9;
    s.bars.density_kg_m3 = get_number(b, "density_kg_m3", name);
    s.bars.diameter_m = get_number(b, "diameter_mm", name) * 1e-3;
    s.bars.incident_length_m = get_number(b, "incident_length_mm", name) * 1e-3;
    s.bars.transmission_length_m = get_number(b, "transmission_length_mm", name) * 1e-3;
    s.bars.poisson = get_number(j, "bar_poisson", name);
    s.incident_gauge_m = get_number(b, "incident_gauge_mm", name) * 1e-3;
    s.transmission_gauge_m = get_number(b, "transmission_gauge_mm", name) * 1e-3;
    const json& sp = j.at("specimen");
    s.specimen.type = sp.at("type").get<std::string>();
    s.specimen.diameter_m = get_number(sp, "diameter_mm", name) * 1e-3;
    s.specimen.length_m = get_number(sp, "length_mm", name) * 1e-3;
    s.specimen.modulus_Pa = get_number(sp, "modulus_GPa", name) * 1e9;
    s.specimen.poisson = get_number(sp, "poisson", name);
    s.pulse_duration_s = get_number(j, "pulse_duration_us", name) * 1e-6;
    s.lead_s = get_number(j, "pulse_lead_us", name) * 1e-6;
    if (j.contains("analysis")) {
      const json& a = j.at("analysis");
      s.options.definitions = a.at("definitions").get<std::string>();
      s.options.stress = a.at("stress").get<std::string>();
      s.options.strain_rate = a.at("strain_rate").get<std::string>();
      s.options.loading_rate = a.at("loading_rate").get<std::string>();
      s.options.rise_from = get_number(a, "rate_rise_from", name);
      s.options.rise_to = get_number(a, "rate_rise_to", name);
    }
    // The loading window: the incident pulse at face a (its lead, toe to end) and 10 us for the
    // specimen's transit to face b; the waves after it (unloading, end reflections) are not analysed.
    s.options.window_end_s = s.lead_s + s.pulse_duration_s + 10e-6;
    const std::filesystem::path folder = record_json.parent_path();
    s.incident_wave_file = folder / j.at("incident_wave_file").get<std::string>();
    const std::filesystem::path waves = folder / j.at("measured_waves_file").get<std::string>();
    const std::string waves_text = read_input_file(waves.string(), kMaxRecordBytes);
    const std::string pulse_text = read_input_file(s.incident_wave_file.string(), kMaxRecordBytes);
    s.content_hash = hex64(fnv1a(summary_text + '\0' + pulse_text + '\0' + waves_text));
    std::istringstream w(waves_text);
    std::string line;
    std::getline(w, line);
    std::vector<double> tt, a, b2, c;
    std::size_t number = 1;
    while (std::getline(w, line)) {
      ++number;
      if (blank(line)) continue;
      std::istringstream row(line);
      double v[4];
      char comma;
      if (!(row >> v[0] >> comma >> v[1] >> comma >> v[2] >> comma >> v[3]))
        fail(waves.string() + ":" + std::to_string(number) + ": expected 4 numbers (time_us and three strains)");
      tt.push_back(v[0] * 1e-6);
      a.push_back(v[1]);
      b2.push_back(v[2]);
      c.push_back(v[3]);
      if (tt.size() > kMaxRecordRows) fail(waves.string() + ": too many rows");
    }
    if (tt.size() < 10) fail(waves.string() + ": fewer than 10 rows");
    const double dt = (tt.back() - tt.front()) / double(tt.size() - 1);
    s.faces = FaceStrains{Signal{tt.front(), dt, a}, Signal{tt.front(), dt, b2}, Signal{tt.front(), dt, c}};
  } catch (const json::exception& e) {
    fail(name + ": " + e.what());
  }
  return s;
}

}  // namespace shpb::solver::records
