// The scene's packing and world, the kind's run and the record helpers (scene_run.hpp).
#include "solver/scenes/scene_run.hpp"

#include <cmath>
#include <numbers>

namespace shpb::solver {

namespace {

WorldParams scene_params(const Scene& s, double damping) {
  WorldParams p;
  p.law = s.contact.law();
  p.law_style = &s.contact.style();
  p.law_options = s.contact.law_options;
  p.density = s.specimen.density;
  p.damping = damping;
  p.skin = s.solver.skin_ratio * s.specimen.radius_max;
  p.domain_radius = s.solver.domain_radius;
  return p;
}

}  // namespace

Packing scene_genesis(const Scene& s, PackingStats* stats) {
  return generate_packing(s.specimen, genesis_kn(s), stats);
}

World scene_world(const Scene& s, const Packing& packing) {
  const double damping = s.kind->rig == TestRig::bars ? s.shpb.damping : s.loading.damping;
  World world = bonded_world(packing, s.specimen, scene_params(s, damping));
  if (s.kind->axis_along_x)
    for (auto& x : world.particles.x) x = Vec3(x.z(), x.y(), -x.x());  // cylinder axis z -> x (the bars)
  return world;
}

RunRecord run_kind(const Scene& s, World world, const RunContext& context) {
  return s.kind->run(s, std::move(world), context);
}

Eigen::Matrix3d contact_stress(const World& world, const Vec3& center, double radius, double thickness) {
  Eigen::Matrix3d sigma = Eigen::Matrix3d::Zero();
  const Particles& p = world.particles;
  const LawStyle& law = *world.params.law_style;
  auto add = [&](const Contact& c) {
    const Vec3 d = p.x[c.j] - p.x[c.i];
    const double dist = d.norm();
    const Vec3 n = d / dist;
    const double delta = p.radius[c.i] + p.radius[c.j] - dist;
    const Vec3 point = p.x[c.i] + (p.radius[c.i] - 0.5 * delta) * n;
    Vec3 off = point - center;
    off.z() = 0.0;
    if (off.norm() > radius) return;
    const double fn = law.normal_force(world.params, delta - c.h.delta0, c.h.bonded);
    const Vec3 f = fn * n + c.h.fs;  // on j, compression along +n
    // sigma = -(1/V) sum f (x) l with l the branch vector i -> j (tension positive).
    sigma -= f * d.transpose();
  };
  for (const auto& c : world.bonds) add(c);
  for (const auto& c : world.contacts) add(c);
  return sigma / (std::numbers::pi * radius * radius * thickness);
}

void finish_record(RunRecord& rec, const World& world, RunClock::time_point t0) {
  rec.steps = world.steps;
  rec.wall_s = std::chrono::duration<double>(RunClock::now() - t0).count();
  rec.bonds = world.bonds.size();
  rec.contacts = world.active_contacts();
  rec.broken_tension = world.broken_tension;
  rec.broken_shear = world.broken_shear;
  rec.exponent_bounded = world.exponent_bounded;
  rec.particles_lost = world.particles_lost;
  rec.cracks = world.events;
  rec.profile = world.profile;
  rec.alternate = world.params.alternate;
}

void take_snapshot(RunRecord& rec, const World& world) {
  Snapshot s;
  s.time = world.time;
  const Particles& p = world.particles;
  for (std::size_t i = 0; i < p.size(); ++i) {
    s.x.insert(s.x.end(), {p.x[i].x(), p.x[i].y(), p.x[i].z()});
    s.v.insert(s.v.end(), {p.v[i].x(), p.v[i].y(), p.v[i].z()});
    s.radius.push_back(p.radius[i]);
  }
  for (const auto& e : world.events) s.broken.insert(s.broken.end(), {e.position.x(), e.position.y(), e.position.z()});
  rec.snapshots.push_back(std::move(s));
}

void add_field(RunRecord& rec, std::string name, ResultValue value) {
  rec.fields.push_back({std::move(name), std::move(value)});
}

void add_dataset(RunRecord& rec, std::string path, std::vector<double> values, std::string units, std::size_t columns) {
  rec.datasets.push_back({std::move(path), std::move(values), columns, std::move(units)});
}

}  // namespace shpb::solver
