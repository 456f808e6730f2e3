#include "sim/grasp_simulator.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "sim/random.h"

namespace taxel::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180;
constexpr double kPalmFaceX = 0.0111;  // the palm's +x face (palm collision box), metres
// Nominal height of the object's centre in front of the palm (before jitter and raising).
constexpr double kCentreZ = -0.030;

constexpr int kNumJoints = 16;
// Flexion joints, which close; the others are drawn per trial and held.
constexpr int kClosing[] = {1, 2, 3, 5, 6, 7, 9, 10, 11, 14, 15};

std::string Number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

Status Range(const char* name, double value, double lo, double hi) {
  if (std::isfinite(value) && value >= lo && value <= hi) return Status::Ok();
  return Status::Error("option " + std::string(name) + ": expected a value in [" + Number(lo) + ", " +
                       Number(hi) + "], found " + Number(value));
}

// Per-trial joint plan: held angles, and open/closed angles of the closing joints.
struct JointPlan {
  std::array<double, kNumJoints> open{}, closed{}, speed{};
  double grip_force = 0;
};

enum class JointState { kClosing, kSqueezing, kHolding };

struct TaxelContact {
  bool active = false;
  Vec3 anchor;
  Vec3 force;        // on the taxel, palm frame
  double normal = 0;  // Hertz normal force magnitude
};

}  // namespace

Status ValidateSimOptions(const SimOptions& o) {
  const NoiseOptions& n = o.noise;
  const PoseOptions& p = o.pose;
  const GraspOptions& g = o.grasp;
  if (o.frames < 1 || o.frames > 10000) {
    return Status::Error("option --frames: expected 1..10000 frames per trial, found " + std::to_string(o.frames));
  }
  if (g.substeps < 1 || g.substeps > 100) {
    return Status::Error("option substeps: expected 1..100, found " + std::to_string(g.substeps));
  }
  for (const Status& s : {
           Range("rate_hz", o.rate_hz, 1, 10000), Range("--noise", n.noise_n, 0, 100),
           Range("--patch-offset", n.patch_offset_n, 0, 100), Range("--taxel-offset", n.taxel_offset_n, 0, 100),
           Range("--drift", n.drift_n, 0, 100), Range("--joint-noise", n.joint_noise_rad, 0, 1),
           Range("--pose-offset-mm", p.offset_mm, 0, 100), Range("--gap-min-mm", p.gap_min_mm, -20, 50),
           Range("--gap-max-mm", p.gap_max_mm, p.gap_min_mm, 50), Range("--rotation-deg", p.rotation_deg, 0, 180),
           Range("--tilt-deg", p.tilt_deg, 0, 180), Range("--size-jitter", p.size_jitter, 0, 0.5),
           Range("--close-time", g.close_time_s, 0.01, 60), Range("--stop-force", g.stop_force_n, 1e-6, 1000),
           Range("--grip-force", g.grip_force_n, g.stop_force_n, 1000),
           Range("--squeeze-rate", g.squeeze_rate, 1e-3, 100),
           Range("max_penetration_mm", g.max_penetration_mm, 0.01, 50),
           Range("--tangential-stiffness", g.tangential_stiffness, 0, 1e6), Range("--spread", g.spread, 0, 0.25),
           Range("contact_force_n", g.contact_force_n, 0, 1000)}) {
    TAXEL_RETURN_IF_ERROR(s);
  }
  return Status::Ok();
}

Expected<GraspSimulator> GraspSimulator::Create(const HandKinematics& hand, const SkinLayout& skin,
                                                const SimOptions& options) {
  TAXEL_RETURN_IF_ERROR(ValidateSimOptions(options));
  if (hand.num_joints() != kNumJoints) {
    return Status::Error("kinematics: expected the Allegro hand's 16 joints (index, middle, ring, thumb), found " +
                         std::to_string(hand.num_joints()));
  }
  GraspSimulator sim(hand, skin, options);
  // Collision points of the moving links: box corners and face centres; points of tip spheres.
  for (size_t l = 1; l < hand.links().size(); ++l) {
    const Link& link = hand.links()[l];
    const int index = static_cast<int>(l);
    if (link.box) {
      const Vec3 c = link.box->centre, h = link.box->size * 0.5;
      for (int k = 0; k < 8; ++k) {
        sim.proxies_.push_back({index, c + Vec3{(k & 1 ? h.x : -h.x), (k & 2 ? h.y : -h.y), (k & 4 ? h.z : -h.z)}});
      }
      for (int axis = 0; axis < 3; ++axis) {
        for (double sign : {-1.0, 1.0}) {
          Vec3 offset;
          (axis == 0 ? offset.x : axis == 1 ? offset.y : offset.z) = sign * h[axis];
          sim.proxies_.push_back({index, c + offset});
        }
      }
    }
    if (link.tip_sphere) {
      const double s = std::sqrt(0.5);
      for (const Vec3& d : {Vec3{1, 0, 0}, Vec3{-1, 0, 0}, Vec3{0, 1, 0}, Vec3{0, -1, 0}, Vec3{0, 0, 1},
                            Vec3{s, 0, s}, Vec3{-s, 0, s}, Vec3{0, s, s}, Vec3{0, -s, s}}) {
        sim.proxies_.push_back({index, d * kTipRadius});
      }
    }
  }
  return sim;
}

std::array<double, 3> GraspSimulator::StaticReading(const PlacedTaxel& t, const PlacedObject& object) {
  const double distance = object.Distance(t.position);
  if (!(distance < 0)) return {0, 0, 0};
  const double depth = -distance;
  const Vec3 f = object.Normal(t.position) * (object.stiffness() * depth * std::sqrt(depth));
  return {Dot(f, t.u), Dot(f, t.v), -Dot(f, t.normal)};
}

Expected<TrialResult> GraspSimulator::Run(const GraspObject& object, int trial) const {
  const SimOptions& o = options_;
  const HandKinematics& hand = *hand_;
  const SkinLayout& skin = *skin_;
  const size_t num_taxels = skin.num_taxels();
  const uint64_t object_key = HashName(object.name);
  const uint64_t trial_key = static_cast<uint64_t>(trial);
  Rng pose_rng(MixKeys(o.seed, object_key, trial_key, 1));
  Rng grasp_rng(MixKeys(o.seed, object_key, trial_key, 2));
  Rng noise_rng(MixKeys(o.seed, object_key, trial_key, 3));

  TrialResult result;
  result.object = object.name;
  result.trial = trial;
  result.frames = o.frames;
  result.num_taxels = static_cast<int>(num_taxels);
  result.labels = object.labels;

  // --- The grasp: held joints, open and closed poses, closing speeds, grip force.
  JointPlan plan;
  const auto& joints = hand.joints();
  auto clamp = [&](int k, double v) { return std::clamp(v, joints[k].lower, joints[k].upper); };
  for (int k : {0, 8}) plan.open[k] = grasp_rng.Uniform(-0.1, 0.1);
  plan.open[4] = grasp_rng.Uniform(-0.05, 0.05);
  plan.open[12] = grasp_rng.Uniform(1.15, 1.39);
  plan.open[13] = grasp_rng.Uniform(0.0, 0.25);
  for (int f = 0; f < 3; ++f) {
    for (int k = 1; k <= 3; ++k) {
      plan.open[4 * f + k] = grasp_rng.Uniform(-0.15, -0.05);
      plan.closed[4 * f + k] = (k == 2 ? 1.6 : 1.5) - grasp_rng.Uniform(0, 0.05);
    }
  }
  plan.open[14] = grasp_rng.Uniform(-0.18, -0.10);
  plan.open[15] = grasp_rng.Uniform(-0.15, -0.05);
  plan.closed[14] = 1.55 - grasp_rng.Uniform(0, 0.05);
  plan.closed[15] = 1.6 - grasp_rng.Uniform(0, 0.05);
  const double close_time = o.grasp.close_time_s * grasp_rng.Uniform(0.9, 1.1);
  plan.grip_force = o.grasp.stop_force_n +
                    (o.grasp.grip_force_n - o.grasp.stop_force_n) * grasp_rng.Uniform(0.7, 1.3);
  for (int k = 0; k < kNumJoints; ++k) {
    plan.open[k] = clamp(k, plan.open[k]);
    plan.closed[k] = clamp(k, plan.closed[k]);
    plan.speed[k] = (plan.closed[k] - plan.open[k]) / close_time;
  }

  // --- The object's size and pose.
  const PoseOptions& po = o.pose;
  const double j = po.size_jitter;
  result.scale = Vec3{pose_rng.Uniform(1 - j, 1 + j), pose_rng.Uniform(1 - j, 1 + j), pose_rng.Uniform(1 - j, 1 + j)};
  result.flipped = pose_rng.Uniform() < 0.5;
  result.rotation_deg = Vec3{pose_rng.Uniform(-po.rotation_deg, po.rotation_deg),
                             pose_rng.Uniform(-po.tilt_deg, po.tilt_deg),
                             pose_rng.Uniform(-po.rotation_deg, po.rotation_deg) / 2};
  const Mat3 R = RotX(result.rotation_deg.x * kDeg) * RotZ(result.rotation_deg.z * kDeg) *
                 RotY(result.rotation_deg.y * kDeg) * (result.flipped ? RotX(kPi) : Mat3::Identity());
  const Shape scaled = object.shape.Scaled(result.scale);
  const Mat3 Rt = R.Transposed();
  const double gap = pose_rng.Uniform(po.gap_min_mm, po.gap_max_mm) / 1e3;
  const double offset = po.offset_mm / 1e3;
  Vec3 centre;
  centre.x = kPalmFaceX + gap + scaled.Support(Rt * Vec3{-1, 0, 0});
  centre.y = pose_rng.Uniform(-offset, offset);
  centre.z = kCentreZ + pose_rng.Uniform(-offset, offset);
  const double raise_jitter = pose_rng.Uniform(0, offset);
  {
    // Bumps may stand out of the smooth shape's extent: moved out until the gap holds over the
    // palm's face (a grid over its collision box's +x face), never in.
    const Link& palm = hand.links()[0];
    const Vec3 size = palm.box ? palm.box->size : Vec3{0.0408, 0.113, 0.095};
    const Vec3 mid = palm.box ? palm.box->centre : Vec3{-0.0093, 0, -0.0475};
    for (int iteration = 0; iteration < 3; ++iteration) {
      const PlacedObject trial_object(object, result.scale, Pose{R, centre});
      double nearest = 1.0;
      for (int a = 0; a <= 12; ++a) {
        for (int b = 0; b <= 10; ++b) {
          const Vec3 p{kPalmFaceX, mid.y + size.y * (a / 12.0 - 0.5), mid.z + size.z * (b / 10.0 - 0.5)};
          if (!trial_object.SurelyOutside(p)) nearest = std::min(nearest, trial_object.Distance(p));
        }
      }
      if (nearest >= gap - 1e-5) break;
      centre.x += gap - nearest;
    }
  }
  {
    // Raised in 1 mm steps until the opened thumb is clear by 1 mm; a raised object is then
    // raised by a further uniform 0..offset, so large objects vary in height too.
    std::vector<double> q_open(plan.open.begin(), plan.open.end());
    const std::vector<Pose> open_poses = hand.Forward(q_open);
    std::vector<Vec3> thumb;
    for (const Proxy& p : proxies_) {
      if (hand.IsDescendant(p.link, joints[12].link)) thumb.push_back(open_poses[p.link].Apply(p.point));
    }
    for (const SkinTaxel& t : skin.taxels()) {
      if (hand.IsDescendant(t.link, joints[12].link)) thumb.push_back(open_poses[t.link].Apply(t.position));
    }
    bool raised = false;
    for (int step = 0; step < 150; ++step) {
      const PlacedObject trial_object(object, result.scale, Pose{R, centre});
      bool clear = true;
      for (const Vec3& p : thumb) clear = clear && (trial_object.SurelyOutside(p) || trial_object.Distance(p) > 1e-3);
      if (clear) break;
      centre.z += 1e-3;
      raised = true;
    }
    if (raised) centre.z += raise_jitter;
  }
  result.centre_mm = centre * 1e3;
  result.object_pose = Pose{R, centre};
  const PlacedObject placed(object, result.scale, result.object_pose);

  // What each closing joint carries: taxels and collision points on its link and beyond.
  std::vector<std::vector<uint32_t>> carried_taxels(kNumJoints);
  std::vector<std::vector<uint32_t>> carried_proxies(kNumJoints);
  for (int k : kClosing) {
    const int link = joints[k].link;
    for (size_t t = 0; t < num_taxels; ++t) {
      if (hand.IsDescendant(skin.taxels()[t].link, link)) carried_taxels[k].push_back(static_cast<uint32_t>(t));
    }
    for (size_t p = 0; p < proxies_.size(); ++p) {
      if (hand.IsDescendant(proxies_[p].link, link)) carried_proxies[k].push_back(static_cast<uint32_t>(p));
    }
  }

  // --- Per-trial sensor offsets.
  const NoiseOptions& no = o.noise;
  const size_t num_patches = skin.patches().size();
  std::vector<std::array<double, 3>> patch_offset(num_patches), drift(num_patches, {0, 0, 0});
  std::vector<std::array<double, 3>> taxel_offset(num_taxels);
  for (auto& v : patch_offset) for (double& a : v) a = noise_rng.Normal(no.patch_offset_n);
  for (auto& v : taxel_offset) for (double& a : v) a = noise_rng.Normal(no.taxel_offset_n);

  // --- Simulation.
  std::array<double, kNumJoints> q = plan.open;
  std::array<JointState, kNumJoints> state;
  state.fill(JointState::kClosing);
  std::vector<Pose> poses;
  std::vector<PlacedTaxel> placed_taxels;
  std::vector<TaxelContact> contact(num_taxels);
  const GraspOptions& go = o.grasp;
  const double dt = 1.0 / (o.rate_hz * go.substeps);
  const double kt = go.tangential_stiffness;
  const double mu = placed.friction();
  const double max_pen = go.max_penetration_mm / 1e3;
  std::vector<double> qv(kNumJoints);

  auto evaluate = [&]() {
    std::copy(q.begin(), q.end(), qv.begin());
    hand.Forward(qv, poses);
    skin.Place(poses, placed_taxels);
    for (size_t t = 0; t < num_taxels; ++t) {
      TaxelContact& c = contact[t];
      const Vec3& p = placed_taxels[t].position;
      const double distance = placed.SurelyOutside(p) ? 1.0 : placed.Distance(p);
      if (!(distance < 0)) {
        c.active = false;
        c.force = Vec3{};
        c.normal = 0;
        continue;
      }
      const double depth = -distance;
      c.normal = placed.stiffness() * depth * std::sqrt(depth);
      const Vec3 m = placed.Normal(p);
      if (!c.active) {
        c.active = true;
        c.anchor = p;
      }
      const Vec3 slide = p - c.anchor;
      const Vec3 tangential = slide - m * Dot(m, slide);
      const double length = Norm(tangential);
      Vec3 shear = tangential * (-kt);
      const double limit = mu * c.normal;
      if (kt * length > limit && length > 0) {
        c.anchor = p - tangential * (limit / (kt * length));  // slips: the spring stays at the limit
        shear = tangential * (-limit / length);
      }
      c.force = m * c.normal + shear;
    }
  };
  auto step_joints = [&]() {
    for (int k : kClosing) {
      if (state[k] == JointState::kHolding) continue;
      const double rate = state[k] == JointState::kClosing ? plan.speed[k] : std::min(plan.speed[k], go.squeeze_rate);
      q[k] += rate * dt;
      if (q[k] >= plan.closed[k]) {
        q[k] = plan.closed[k];
        state[k] = JointState::kHolding;
      }
    }
  };
  // Fast closing until the carried force passes stop_force_n, then slow until grip_force.
  auto update_states = [&]() {
    for (int k : kClosing) {
      if (state[k] == JointState::kHolding) continue;
      double force = 0;
      for (uint32_t t : carried_taxels[k]) force += contact[t].normal;
      if (force >= plan.grip_force) {
        state[k] = JointState::kHolding;
        continue;
      }
      if (force >= go.stop_force_n) state[k] = JointState::kSqueezing;
      for (uint32_t p : carried_proxies[k]) {
        const Vec3 w = poses[proxies_[p].link].Apply(proxies_[p].point);
        if (!placed.SurelyOutside(w) && placed.Distance(w) < -max_pen) {
          state[k] = JointState::kHolding;  // a touch where there is no skin
          break;
        }
      }
    }
  };

  const int frames = o.frames;
  const int max_wait = static_cast<int>(std::ceil((close_time + 1.0) * o.rate_hz));
  result.tactile.assign(static_cast<size_t>(frames) * num_taxels * 3, 0.f);
  result.positions.assign(static_cast<size_t>(frames) * num_taxels * 3, 0.f);
  result.joints.assign(static_cast<size_t>(frames) * kNumJoints, 0.f);
  std::vector<PlacedTaxel> measured_taxels;
  std::vector<Pose> measured_poses;
  std::vector<std::array<double, 3>> raw(num_taxels);
  double normal_sum = 0;
  uint64_t in_contact = 0;

  evaluate();
  int recorded = 0;
  for (int frame = 0; recorded < frames; ++frame) {
    if (frame > 0) {
      for (int s = 0; s < go.substeps; ++s) {
        step_joints();
        evaluate();
        update_states();
      }
    } else {
      update_states();
    }
    if (recorded == 0) {
      bool touching = false;
      for (const TaxelContact& c : contact) touching = touching || c.normal > go.contact_force_n;
      if (!touching && frame < max_wait) continue;
      result.start_frame = frame;
      result.touched = touching;
    }
    // One recorded frame: joints as measured, positions from them, readings.
    float* joint_out = &result.joints[static_cast<size_t>(recorded) * kNumJoints];
    for (int k = 0; k < kNumJoints; ++k) {
      qv[k] = q[k] + noise_rng.Normal(no.joint_noise_rad);
      joint_out[k] = static_cast<float>(qv[k]);
    }
    hand.Forward(qv, measured_poses);
    skin.Place(measured_poses, measured_taxels);
    for (size_t t = 0; t < num_taxels; ++t) {
      const PlacedTaxel& frame_t = placed_taxels[t];
      const Vec3& f = contact[t].force;
      raw[t] = {Dot(f, frame_t.u), Dot(f, frame_t.v), -Dot(f, frame_t.normal)};
      normal_sum += contact[t].normal;
      in_contact += contact[t].active ? 1 : 0;
    }
    for (auto& d : drift) for (double& a : d) a += noise_rng.Normal(no.drift_n);
    const size_t base = static_cast<size_t>(recorded) * num_taxels * 3;
    for (size_t t = 0; t < num_taxels; ++t) {
      const int patch = skin.taxels()[t].patch;
      std::array<double, 3> value = raw[t];
      for (uint32_t n : skin.neighbours(t)) {
        for (int a = 0; a < 3; ++a) value[a] += go.spread * raw[n][a];
      }
      for (int a = 0; a < 3; ++a) {
        value[a] += patch_offset[patch][a] + taxel_offset[t][a] + drift[patch][a] + noise_rng.Normal(no.noise_n);
        result.tactile[base + 3 * t + a] = static_cast<float>(value[a]);
      }
      const Vec3& p = measured_taxels[t].position;
      result.positions[base + 3 * t + 0] = static_cast<float>(p.x);
      result.positions[base + 3 * t + 1] = static_cast<float>(p.y);
      result.positions[base + 3 * t + 2] = static_cast<float>(p.z);
    }
    ++recorded;
  }
  const double taxel_frames = static_cast<double>(frames) * num_taxels;
  result.mean_normal_n = normal_sum / taxel_frames;
  result.contact_fraction = in_contact / taxel_frames;
  return result;
}

}  // namespace taxel::sim
