// World::step and the per-particle stages of the bonded-particle model. The contact loop, the hot
// path, is the law's template pass (contact_loop.hpp), reached through the law's table entry.
#include "solver/dem/world.hpp"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <sstream>
#include <stdexcept>
#include <string>

#include "solver/fnv1a.hpp"
#include "solver/errors.hpp"
#include "solver/dem/particle_kernel.hpp"
#include "solver/dem/state_stream.hpp"
#include "solver/dem/task_pool.hpp"

namespace shpb::solver {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::uint64_t pair_key(std::int32_t i, std::int32_t j) {
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(i)) << 32) | static_cast<std::uint32_t>(j);
}

}  // namespace

bool threads_available() {
#if defined(SHPB_THREADS)
  return true;
#else
  return false;
#endif
}

double EnergyLedger::relative_error() const {
  const double in = initial + wall_work + coupled_input;
  const double out = kinetic + elastic + damping + friction + released + lost;
  const double scale = std::max({std::abs(in), std::abs(out), 1e-300});
  return std::abs(in - out) / scale;
}

World::World() = default;
World::~World() = default;
World::World(World&&) noexcept = default;
World& World::operator=(World&&) noexcept = default;

void World::start() {
  if (params.skin <= 0.0) params.skin = 0.2 * particles.max_radius();
  verlet_ = VerletTracker(params.skin);
  bond_keys_.clear();
  for (const auto& b : bonds) bond_keys_.push_back(pair_key(b.i, b.j));
  std::sort(bond_keys_.begin(), bond_keys_.end());
  for (std::size_t i = 0; i < particles.size(); ++i) {
    particles.f[i].setZero();
    particles.torque[i].setZero();
  }
  if (bond_state.size() != bonds.size() * params.law_style->bond_state) params.law_style->init_bond_states(*this);
  update_neighbours();
  compute_contact_forces();
  compute_wall_forces();
  energy = EnergyLedger{};
  energy.kinetic = kinetic_energy();
  energy.elastic = elastic_energy();
  energy.initial = energy.kinetic + energy.elastic;
}

void World::step() {
  begin_step();
  particle_forces();
  end_step();
}

void World::begin_step() {
  const double dt = params.dt;
  const auto t0 = Clock::now();
  if (particles_awake) kick_drift(dt);  // v(t + dt/2), x(t + dt); f, torque cleared for t + dt
  time += dt;
  profile.integrate += seconds_since(t0);
}

void World::particle_forces() {
  if (!particles_awake) return;
  auto t0 = Clock::now();
  update_neighbours();
  profile.neighbours += seconds_since(t0);

  t0 = Clock::now();
  compute_contact_forces();
  profile.contacts += seconds_since(t0);

  t0 = Clock::now();
  compute_wall_forces();
  profile.walls += seconds_since(t0);
}

void World::end_step() {
  const double dt = params.dt;
  const auto t0 = Clock::now();
  if (particles_awake) {
    damp_kick_and_check(0.5 * dt);  // v(t + dt); throws on a non-finite state
    freeze_escaped();
  }
  ++steps;
  profile.integrate += seconds_since(t0);
}

// First half kick and drift in one pass over the particles (particle_kernel.hpp: the arithmetic
// of a separate kick and drift, element by element), clearing the force accumulators once their
// forces at t are used.
void World::kick_drift(double dt) {
  const std::size_t n = particles.size();
  const ParticleRanges r = particle_ranges(particle_threads(false));
  // Each particle on its own: threads change nothing but the time. Each task then asks the
  // neighbour list's question of the particles it has just moved, while they are in its cache:
  // update_neighbours takes the answers instead of a serial pass over every position.
  const bool check = verlet_.built_for(particles);
  drift_moved_.assign(r.count, 0);
  auto chunk = [&](std::size_t c, int) {
    const auto [b, e] = r.range(c, n);
    kick_drift_range(particles, b, e, dt, params.rotation);
    if (check) drift_moved_[c] = verlet_.moved(particles, b, e) ? 1 : 0;
  };
  if (r.threaded) task_pool().run(r.count, chunk);
  else chunk(0, 0);
  drift_checked_step_ = check ? steps : -1;
  for (auto& w : walls) w.point += dt * w.velocity;
}

// The particle passes' tasks with threads: the contact pass's segments while their plan is for
// these particles, so that each segment's particles are drifted, summed and kicked on the core
// that owns them (TaskPool: a task runs on its owner); chunks of 1024 otherwise.
World::ParticleRanges World::particle_ranges(int threads) const {
  ParticleRanges r;
  const std::size_t n = particles.size();
  r.threaded = threads > 1 && threads_available();
  if (!r.threaded) return r;
  if (segments_.usable && segments_.particles == n && segments_.particle_begin.size() > 2) {
    r.begin = &segments_.particle_begin;
    r.count = segments_.particle_begin.size() - 1;
  } else {
    r.count = (n + ParticleRanges::kChunk - 1) / ParticleRanges::kChunk;
  }
  return r;
}

// Damping, the second half kick and the finite check in one pass over the particles
// (particle_kernel.hpp: SIMD lanes, the damping work summed in one fixed order).
void World::damp_kick_and_check(double half_dt) {
  KickTotals t;
  const int threads = particle_threads(true);
  if (threads > 1 && threads_available() && params.damping == 0.0) {
    // Without damping nothing is summed but the check: on threads, over the drift's ranges.
    const std::size_t n = particles.size();
    const ParticleRanges r = particle_ranges(threads);
    kick_checks_.assign(r.count, 0.0);
    task_pool().run(r.count, [&](std::size_t c, int) {
      const auto [b, e] = r.range(c, n);
      kick_checks_[c] = kick_check_range(particles, half_dt, params.rotation, b, e).check;
    });
    for (const double c : kick_checks_) t.check += c;
  } else {
    t = damp_kick_check(particles, params.damping, params.dt, half_dt, params.rotation);
  }
  energy.damping += t.lost;  // exactly 0 without damping
  // NaN or infinity anywhere makes the sum non-finite; then find and name the culprit.
  if (!std::isfinite(t.check)) report_non_finite();
}

// A particle past domain_radius has left the region of interest (a fragment flying off): it is
// frozen where it is so that it costs nothing and cannot blow up the cell grid. Its kinetic energy
// leaves the system and is booked as `lost`; a fixed particle does no work, so the ledger closes.
void World::freeze_escaped() {
  if (params.domain_radius <= 0.0) return;
  Particles& p = particles;
  const double limit2 = params.domain_radius * params.domain_radius;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if ((p.x[i] - params.domain_center).squaredNorm() <= limit2) continue;
    const bool frozen = p.inv_mass[i] == 0.0 && p.inv_inertia[i] == 0.0 && p.v[i].isZero(0.0) && p.omega[i].isZero(0.0);
    if (frozen) continue;  // frozen (or pinned at rest) already: counted once
    double e = 0.5 * p.mass[i] * p.v[i].squaredNorm();
    if (p.inv_inertia[i] > 0.0) e += 0.5 * p.omega[i].squaredNorm() / p.inv_inertia[i];
    energy.lost += e;
    p.v[i].setZero();
    p.omega[i].setZero();
    p.inv_mass[i] = 0.0;
    p.inv_inertia[i] = 0.0;
    ++particles_lost;
  }
}

void World::update_neighbours() {
  // This step's drift answered for every particle against this same list (built_for: a list reset
  // since then has no positions and is rebuilt); an answer is used once.
  const bool answered = drift_checked_step_ == steps && verlet_.built_for(particles);
  drift_checked_step_ = -1;
  const bool rebuild = answered
                           ? std::find(drift_moved_.begin(), drift_moved_.end(), std::uint8_t{1}) != drift_moved_.end()
                           : verlet_.needs_rebuild(particles);
  if (!rebuild) return;
  const std::vector<Pair> pairs = find_pairs(particles, params.skin);
  std::vector<Contact> fresh;
  fresh.reserve(pairs.size());
  // Pairs, bond keys and contacts are all sorted by (i, j): one merge leaves out the bonds and
  // carries the contacts' shear history over.
  std::size_t old = 0, bond = 0;
  for (const auto& [i, j] : pairs) {
    const std::uint64_t key = pair_key(i, j);
    while (bond < bond_keys_.size() && bond_keys_[bond] < key) ++bond;
    if (bond < bond_keys_.size() && bond_keys_[bond] == key) continue;
    Contact c{i, j, ContactHistory{}};
    while (old < contacts.size() && pair_key(contacts[old].i, contacts[old].j) < key) ++old;
    if (old < contacts.size() && contacts[old].i == i && contacts[old].j == j) c.h = contacts[old].h;
    fresh.push_back(c);
  }
  contacts.swap(fresh);
  verlet_.mark_built(particles);
  ++neighbour_builds;
  // Broken bonds with no shear force whose gap exceeds the skin cannot touch before the next build
  // (until then no particle moves more than skin / 2, the same guarantee as the contact list's), so
  // the law would return at once for each of them every step, writing nothing: the contact loop
  // skips them. The factor keeps rounding of the distances far from deciding.
  bond_dormant_.assign(bonds.size(), 0);
  for (std::size_t b = 0; b < bonds.size(); ++b) {
    const Contact& c = bonds[b];
    if (c.h.bonded || c.h.fs.squaredNorm() != 0.0) continue;
    const double reach = particles.radius[c.i] + particles.radius[c.j] - c.h.delta0;
    bond_dormant_[b] = (particles.x[c.j] - particles.x[c.i]).norm() > reach + 1.000001 * params.skin;
  }
}

namespace {

// The knobs PassAlternation may switch: each one's name and its field of WorldParams.
struct AlternateKnob {
  PassAlternation::Knob knob;
  const char* name;
  int WorldParams::*field;
};
constexpr AlternateKnob kAlternateKnobs[] = {{PassAlternation::Knob::threads, "threads", &WorldParams::threads},
                                             {PassAlternation::Knob::bond_block, "bond_block", &WorldParams::bond_block},
                                             {PassAlternation::Knob::row_scatter, "row_scatter", &WorldParams::row_scatter},
                                             {PassAlternation::Knob::prefetch, "prefetch", &WorldParams::prefetch}};

const AlternateKnob* alternate_knob(PassAlternation::Knob knob) {
  for (const AlternateKnob& k : kAlternateKnobs)
    if (k.knob == knob) return &k;
  return nullptr;
}

}  // namespace

const char* knob_name(PassAlternation::Knob knob) {
  const AlternateKnob* k = alternate_knob(knob);
  return k ? k->name : "none";
}

PassAlternation parse_alternation(const std::string& text, int max_threads) {
  using Knob = PassAlternation::Knob;
  std::string names;
  for (const AlternateKnob& k : kAlternateKnobs) names += (names.empty() ? "" : ", ") + std::string(k.name);
  const std::string expected =
      "expected KNOB=A,B with KNOB one of " + names + " and A, B two different integers in its range";
  const auto fail = [&](const std::string& why) {
    throw std::invalid_argument("'" + text + "': " + why + "; " + expected);
  };
  const int threads = std::max(1, max_threads), block = static_cast<int>(BondScratch::kEntries);
  // What each knob accepts, as a test and in words.
  const auto accepts = [&](Knob knob, int x) {
    switch (knob) {
      case Knob::threads: return x == 1 || x == threads;
      case Knob::bond_block: return x == 0 || (x >= 8 && x <= block);
      case Knob::row_scatter: return x >= -1 && x <= 1;
      default: return x == -1 || x == 0;  // prefetch
    }
  };
  const auto accepted = [&](Knob knob) -> std::string {
    switch (knob) {
      case Knob::threads: return "1 or the run's threads (" + std::to_string(threads) + ")";
      case Knob::bond_block: return "0 or one of 8 to " + std::to_string(block);
      case Knob::row_scatter: return "one of -1 to 1";
      default: return "-1 or 0";
    }
  };
  const std::size_t eq = text.find('=');
  if (eq == std::string::npos) fail("no '='");
  const std::string name = text.substr(0, eq), rest = text.substr(eq + 1);
  const AlternateKnob* knob = nullptr;
  for (const AlternateKnob& k : kAlternateKnobs)
    if (name == k.name) knob = &k;
  if (!knob) fail("'" + name + "' is not a knob");
  const std::size_t comma = rest.find(',');
  if (comma == std::string::npos || rest.find(',', comma + 1) != std::string::npos) fail("not two values");
  PassAlternation a;
  const std::string values[2] = {rest.substr(0, comma), rest.substr(comma + 1)};
  for (int k = 0; k < 2; ++k) {
    const std::string& v = values[k];
    int x = 0;
    const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), x);
    if (v.empty() || ec != std::errc() || end != v.data() + v.size()) fail("'" + v + "' is not an integer");
    if (!accepts(knob->knob, x)) fail(name + " " + v + " is not " + accepted(knob->knob));
    a.values[k] = x;
  }
  if (a.values[0] == a.values[1]) fail("the two values are the same");
  a.knob = knob->knob;
  return a;
}

void World::compute_contact_forces() {
  const PassAlternation& a = params.alternate;
  const AlternateKnob* const switched = alternate_knob(a.knob);
  if (!switched) {
    params.law_style->contact_pass(*this);
    return;
  }
  int& knob = params.*(switched->field);
  const std::int64_t call = alternate_calls_++;
  const int side = a.side(call);
  const int kept = knob;
  knob = a.values[side];
  const auto t0 = Clock::now();
  params.law_style->contact_pass(*this);
  if (a.timed(call)) {
    profile.alternate_s[side] += seconds_since(t0);
    ++profile.alternate_passes[side];
  }
  knob = kept;  // the other stages see the world's own value
}

// With `alternate` switching the threads, a step's particle passes take the threads of its contact
// pass, so that the side of one thread is a whole one-thread step: with the drift on two threads,
// the one-thread contact pass after it read half the particles from the other core's cache and
// took 1.2-1.5x the time of a plain one-thread run's pass (the paper bench), which made two
// threads look faster than they are (docs/performance.md, "Within one process").
int World::particle_threads(bool contact_pass_done) const {
  const PassAlternation& a = params.alternate;
  if (a.knob != PassAlternation::Knob::threads) return params.threads;
  const std::int64_t call = alternate_calls_ - (contact_pass_done ? 1 : 0);
  return call < 0 ? params.threads : a.values[a.side(call)];
}

// Cuts the particles into `count` contiguous segments of about equal work (own bonds, and border
// bonds at PassSegments::kBorderCost) and finds each segment's own bonds and contacts, its border
// and its split (PassSegments). Made again at every neighbour
// build (the contacts change) and whenever the arrays it was made for change.
void World::plan_segments(std::size_t count) {
  PassSegments& g = segments_;
  if (g.builds == neighbour_builds && g.bonds == bonds.data() && g.n_bonds == bonds.size() &&
      g.contacts == contacts.data() && g.n_contacts == contacts.size() && g.particles == particles.size() &&
      g.count == count)
    return;
  g.builds = neighbour_builds;
  g.bonds = bonds.data();
  g.n_bonds = bonds.size();
  g.contacts = contacts.data();
  g.n_contacts = contacts.size();
  g.particles = particles.size();
  g.count = count;
  // The plan needs i < j and the arrays sorted by i (find_pairs and genesis make them so).
  auto sorted = [](const std::vector<Contact>& list) {
    for (std::size_t k = 0; k < list.size(); ++k)
      if (list[k].j <= list[k].i || (k > 0 && list[k].i < list[k - 1].i)) return false;
    return true;
  };
  g.usable = count > 1 && !bonds.empty() && sorted(bonds) && sorted(contacts);
  if (!g.usable) return;
  const auto n = static_cast<std::int32_t>(particles.size());
  // Segment s's work: its own bonds and its border's, each border bond kBorderCost own bonds. The
  // border counts are the last plan's where it had as many segments (they change little between
  // neighbour builds), none at first.
  std::vector<double> borders(count, 0.0);
  const bool known = g.bond_border.size() == count;
  if (known)
    for (std::size_t s = 0; s < count; ++s) borders[s] = static_cast<double>(g.bond_border[s].size());
  double total = static_cast<double>(bonds.size());
  for (const double b : borders) total += PassSegments::kBorderCost * b;
  g.particle_begin.assign(1, 0);
  double own = 0.0;  // the own bonds of the segments before s
  for (std::size_t s = 1; s < count; ++s) {
    own += std::max(0.0, total / static_cast<double>(count) - PassSegments::kBorderCost * borders[s - 1]);
    const auto b = std::min(bonds.size() - 1, static_cast<std::size_t>(own));
    const std::int32_t first = bonds[b].i;
    if (first > g.particle_begin.back()) g.particle_begin.push_back(first);
  }
  g.particle_begin.push_back(n);
  const std::size_t segs = g.particle_begin.size() - 1;
  auto segment_of = [&](std::int32_t particle) {
    return static_cast<std::size_t>(std::upper_bound(g.particle_begin.begin(), g.particle_begin.end(), particle) -
                                    g.particle_begin.begin()) -
           1;
  };
  auto split = [&](const std::vector<Contact>& list, std::vector<std::size_t>& begin,
                   std::vector<std::vector<std::int32_t>>& border) {
    begin.assign(segs + 1, list.size());
    border.resize(segs);
    for (std::size_t s = 0; s < segs; ++s) {
      const std::int32_t lo = g.particle_begin[s];
      begin[s] = static_cast<std::size_t>(
          std::lower_bound(list.begin(), list.end(), lo, [](const Contact& c, std::int32_t v) { return c.i < v; }) -
          list.begin());
      border[s].clear();
    }
    for (std::size_t k = 0; k < list.size(); ++k) {
      const std::size_t sj = segment_of(list[k].j);
      if (k < begin[sj]) border[sj].push_back(static_cast<std::int32_t>(k));
    }
  };
  split(bonds, g.bond_begin, g.bond_border);
  split(contacts, g.contact_begin, g.contact_border);
  // Each segment's first bond that a later border reads; the last segment's split leaves it as
  // many bonds after the border phase as the others keep on average.
  g.bond_split.assign(g.bond_begin.begin() + 1, g.bond_begin.end());
  for (std::size_t s = 1; s < segs; ++s)
    for (const std::int32_t k : g.bond_border[s]) {
      const std::size_t owner = segment_of(bonds[static_cast<std::size_t>(k)].i);
      g.bond_split[owner] = std::min(g.bond_split[owner], static_cast<std::size_t>(k));
    }
  std::size_t after = 0;
  for (std::size_t s = 0; s + 1 < segs; ++s) after += g.bond_begin[s + 1] - g.bond_split[s];
  after /= std::max<std::size_t>(1, segs - 1);
  g.bond_split[segs - 1] = g.bond_begin[segs] - std::min(after, g.bond_begin[segs] - g.bond_begin[segs - 1]);
  g.work.resize(segs);
  if (!known && segs == count) {  // the first plan: cut again, now that the borders are known
    g.builds = -1;
    plan_segments(count);
  }
}

TaskPool& World::task_pool() {
  const int workers = std::max(1, params.threads);
  if (!pool_ || pool_->workers() != workers) pool_ = std::make_unique<TaskPool>(workers);
  return *pool_;
}

std::size_t PassSegments::bytes() const {
  const auto of = [](const auto& v) { return v.capacity() * sizeof(v[0]); };
  std::size_t n =
      of(particle_begin) + of(bond_begin) + of(contact_begin) + of(bond_split) + of(bond_border) + of(contact_border) +
      of(work);
  for (const auto& v : bond_border) n += of(v);
  for (const auto& v : contact_border) n += of(v);
  for (const Work& w : work)
    n += of(w.bond_j) + of(w.contact_j) + of(w.events) + of(w.bond_terms) + of(w.contact_terms);
  return n;
}

void World::compute_wall_forces() {
  const WallReach reach{neighbour_builds, params.skin};  // after update_neighbours: see WallReach
  for (auto& w : walls) energy.friction += apply_plane_wall(w, particles, params.dt, params.rotation, &reach);
  for (auto& c : cylinders) apply_cylinder_wall(c, particles);
}

void World::report_non_finite() const {
  const Particles& p = particles;
  // Positions first over all particles: a NaN spreads into its neighbours' forces and velocities
  // within the same step, but only the particle it started in has a non-finite position.
  const char* names[3] = {"position", "velocity", "angular velocity"};
  for (int pass = 0; pass < 3; ++pass)
    for (std::size_t i = 0; i < p.size(); ++i) {
      const Vec3& q = pass == 0 ? p.x[i] : pass == 1 ? p.v[i] : p.omega[i];
      if (q.allFinite()) continue;
      std::ostringstream msg;
      msg << "non-finite particle " << names[pass] << " of particle " << i << " at step " << steps << " (t = " << time
          << " s)";
      throw NumericalError(msg.str());
    }
  // A finite state whose sum overflowed: nothing to report.
}

void World::bond_touching_pairs(double gap_tolerance) {
  bonds.clear();
  contacts.clear();
  for (const auto& [i, j] : find_pairs(particles, gap_tolerance)) {
    Contact c{i, j, ContactHistory{}};
    c.h.delta0 = particles.radius[i] + particles.radius[j] - (particles.x[j] - particles.x[i]).norm();
    c.h.bonded = true;
    bonds.push_back(c);
  }
  params.law_style->init_bond_states(*this);
  verlet_ = VerletTracker(params.skin);  // force a rebuild that excludes the new bonds
  intact_stale_ = true;
}

const std::vector<std::int32_t>* World::intact_list() {
  const std::int64_t broken = broken_tension + broken_shear;
  if (broken <= 0 || static_cast<std::size_t>(broken) * kListedBroken < bonds.size()) return nullptr;
  if (intact_stale_ || intact_for_ != bonds.size()) {
    intact_.clear();
    for (std::size_t b = 0; b < bonds.size(); ++b)
      if (bonds[b].h.bonded) intact_.push_back(static_cast<std::int32_t>(b));
    intact_for_ = bonds.size();
    intact_stale_ = false;
    ++intact_list_builds;
  }
  intact_used_ = true;
  ++listed_passes;
  return &intact_;
}

void World::keep_intact_list(std::size_t events_from) {
  if (!intact_used_) {
    intact_stale_ = true;
    return;
  }
  if (events_from >= events.size()) return;
  // The pass records its breaks in bond order (the serial loop's, joined segment by segment), so
  // one merge with the list removes them. A break it missed would only cost the kernel a skip.
  std::size_t e = events_from;
  std::erase_if(intact_, [&](std::int32_t b) {
    while (e < events.size() && events[e].bond < b) ++e;
    return e < events.size() && events[e].bond == b;
  });
}

std::size_t World::dormant_bonds() const {
  return static_cast<std::size_t>(std::count(bond_dormant_.begin(), bond_dormant_.end(), std::uint8_t{1}));
}

std::size_t World::intact_bonds() const {
  return static_cast<std::size_t>(
      std::count_if(bonds.begin(), bonds.end(), [](const Contact& c) { return c.h.bonded; }));
}

std::size_t World::active_contacts() const {
  std::size_t n = 0;
  const Particles& p = particles;
  for (const auto& c : bonds) n += touching(p, c) ? 1 : 0;
  for (const auto& c : contacts) n += touching(p, c) ? 1 : 0;
  return n;
}

double World::coordination_number() const {
  return particles.size() == 0 ? 0.0
                               : 2.0 * static_cast<double>(intact_bonds()) / static_cast<double>(particles.size());
}

void World::refresh_energy() {
  energy.kinetic = kinetic_energy();
  energy.elastic = elastic_energy();
  energy.wall_work = 0.0;
  for (const auto& w : walls) energy.wall_work += w.work;
}

double World::kinetic_energy() const {
  const Particles& p = particles;
  double e = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    e += 0.5 * p.mass[i] * p.v[i].squaredNorm();
    if (p.inv_inertia[i] > 0.0) e += 0.5 * p.omega[i].squaredNorm() / p.inv_inertia[i];
  }
  return e;
}

double World::elastic_energy() const {
  double e = params.law_style->spring_energy(*this);
  for (const auto& w : walls) e += plane_wall_energy(w, particles);
  for (const auto& c : cylinders) e += cylinder_wall_energy(c, particles);
  return e;
}

std::size_t World::state_bytes() const {
  const auto bytes = [](const auto& v) { return v.capacity() * sizeof(v[0]); };
  const Particles& p = particles;
  std::size_t n = bytes(p.x) + bytes(p.v) + bytes(p.omega) + bytes(p.f) + bytes(p.torque) + bytes(p.radius) +
                  bytes(p.wall_radius) + bytes(p.mass) + bytes(p.inv_mass) + bytes(p.inv_inertia);
  n += bytes(bonds) + bytes(contacts) + bytes(bond_state) + bytes(bond_keys_) + bytes(bond_dormant_) + bytes(intact_) +
       bytes(events) + verlet_.bytes();
  for (const auto& sc : thread_scratch_) n += sc.bytes();
  n += bytes(kick_checks_);
  return n + bond_scratch_.bytes() + bond_front_.bytes() + segments_.bytes();
}

std::uint64_t World::state_hash() const {
  Fnv1a h;
  const Particles& p = particles;
  for (std::size_t i = 0; i < p.size(); ++i) {
    h.add(p.x[i].data(), 3 * sizeof(double));
    h.add(p.v[i].data(), 3 * sizeof(double));
    h.add(p.omega[i].data(), 3 * sizeof(double));
  }
  for (const auto& b : bonds) {
    const unsigned char bonded = b.h.bonded ? 1 : 0;
    h.add(&bonded, 1);
  }
  if (!bond_state.empty()) h.add(bond_state.data(), bond_state.size() * sizeof(double));
  return h.value();
}

bool World::counts_past_static() const { return params.fast_bonds && params.law_style->fast_path; }

template <class Stream, class Self>
void World::state_fields(Stream& s, Self& w) {
  auto& p = w.particles;
  for (auto* a : {&p.x, &p.v, &p.omega, &p.f, &p.torque}) s.io_same_size(*a, "particles");
  for (auto* a : {&p.radius, &p.wall_radius, &p.mass, &p.inv_mass, &p.inv_inertia}) s.io_same_size(*a, "particles");
  s.io_same_size(w.bonds, "bonds");
  s.io(w.contacts);
  s.io_same_size(w.bond_state, "bond states");
  std::uint64_t n_walls = w.walls.size();
  s.io(n_walls);
  if (n_walls != w.walls.size())
    throw StateStreamError("the stored world has " + std::to_string(n_walls) + " plane walls, this run " +
                           std::to_string(w.walls.size()));
  for (auto& wall : w.walls) wall_state_fields(s, wall);
  s.io_same_size(w.cylinders, "cylinder walls");
  s.io(w.energy);
  s.io(w.events);
  s.io(w.time);
  for (auto* c : {&w.steps, &w.exponent_bounded, &w.rate_held, &w.past_static, &w.broken_tension, &w.broken_shear,
                  &w.neighbour_builds, &w.listed_passes, &w.intact_list_builds, &w.particles_lost})
    s.io(*c);
  s.io(w.particles_awake);
  s.io(w.verlet_.built_positions());
  s.io(w.bond_dormant_);
}

void World::save_state(StateWriter& out) const { state_fields(out, *this); }

void World::load_state(StateReader& in) {
  state_fields(in, *this);
  // What depends on the arrays' addresses or on the last pass is made anew.
  segments_ = PassSegments{};
  intact_stale_ = true;
  bond_front_ = BondFrontPrefetch{};
  drift_checked_step_ = -1;
}

}  // namespace shpb::solver
