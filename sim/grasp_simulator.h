// One simulated grasp of the Allegro hand with uSkin: the object is placed at a random pose in
// front of the palm, the fingers close from an open to a closed pose, and every frame (100 Hz)
// records the 16 joint angles, every taxel's position (forward kinematics, palm frame, metres)
// and its 3-axis reading [shear_u, shear_v, normal] in newtons (simulated units).
//
// Deterministic from (seed, object name, trial index): the pose, the grasp and the noise each
// draw from their own stream, so changing a noise option does not change the grasp.
//
// Grasp: per finger, the flexion joints (1-3, 5-7, 9-11 and the thumb's 14-15) move from the
// open to the closed pose in `close_time_s`; abduction (0, 4, 8) and the thumb's opposition and
// rotation (12, 13) are drawn per trial and held. A joint carries the taxels of its link and of
// every link beyond it. When their normal force passes `stop_force_n` the joint slows to
// `squeeze_rate` and closes on until it reaches `grip_force_n` (drawn per trial, 0.7..1.3x),
// then holds. A collision-box corner or tip point it carries `max_penetration_mm` inside the
// object (a touch where there is no skin) stops it at once. So proximal links stop first on
// large objects and the distal ones wrap on: the joint angles depend on the object's shape,
// size and pose. The object's height is raised until the opened thumb, below the palm's
// centre, is clear of it.
//
// Contact per taxel: depth d = -distance of the taxel to the object; normal force k d^1.5 along
// the object's normal; shear from a spring (tangential stiffness) between the taxel and where it
// first touched the surface, slipping at mu times the normal force (Coulomb); a fraction
// `spread` of every reading is added to its 4 grid neighbours. Then per-patch and per-taxel
// offsets (constant per trial), a per-patch random-walk drift and per-frame Gaussian noise.
// Recording starts at the first frame with any taxel's force above `contact_force_n` (or, if
// nothing is touched, one second after the fingers would have closed).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "sim/grasp_objects.h"
#include "sim/hand_kinematics.h"
#include "sim/skin_layout.h"
#include "support/status.h"

namespace taxel::sim {

struct NoiseOptions {
  double noise_n = 0.02;         // per-frame Gaussian noise per taxel and axis (sigma, N)
  // What remains of the offsets after the skin is tared before each grasp, as uSkin users do.
  double patch_offset_n = 0.005;  // per-trial constant offset per patch and axis (sigma, N)
  double taxel_offset_n = 0.005;  // per-trial constant offset per taxel and axis (sigma, N)
  double drift_n = 0.0005;        // per-patch random walk: step per frame per axis (sigma, N)
  double joint_noise_rad = 0.005;  // per-frame Gaussian noise on the joint angles (sigma)
};

struct PoseOptions {
  double offset_mm = 15;        // object centre uniform in +-offset along y and z
  double gap_min_mm = -1.5;     // object's nearest point (bumps too) to the palm face (x = 11.1 mm):
  double gap_max_mm = 2.5;      //   uniform in [min, max]; negative presses into the palm
  double rotation_deg = 20;     // uniform +- about the palm normal (x); half of it about z
  double tilt_deg = 8;          // uniform +- about the object's long axis (y)
  double size_jitter = 0.04;    // each dimension scaled by uniform 1 +- jitter
};

struct GraspOptions {
  double close_time_s = 1.5;       // open to closed pose (per trial +-10%)
  double stop_force_n = 0.5;       // normal force on a joint's taxels that ends the fast closing
  double grip_force_n = 2.0;       // normal force on a joint's taxels at which it holds
  double squeeze_rate = 0.2;       // rad/s between the two
  double max_penetration_mm = 3;   // skinless touch depth that stops a joint
  double tangential_stiffness = 400;  // N/m, shear spring per taxel
  double spread = 0.1;             // fraction of a reading added to each grid neighbour
  double contact_force_n = 0.02;   // "in contact" (recording start, statistics)
  int substeps = 5;                // simulation steps per frame
};

struct SimOptions {
  uint64_t seed = 0;
  int frames = 160;
  double rate_hz = 100;
  NoiseOptions noise;
  PoseOptions pose;
  GraspOptions grasp;
};

// Checks every option's range (sizes are bounded, scales finite and non-negative).
Status ValidateSimOptions(const SimOptions& options);

struct TrialResult {
  std::string object;
  int trial = 0;
  int frames = 0;
  int num_taxels = 0;
  std::vector<float> tactile;    // [frames, taxels, 3]: shear_u, shear_v, normal (N)
  std::vector<float> positions;  // [frames, taxels, 3]: palm frame, metres
  std::vector<float> joints;     // [frames, 16]: radians, driver order
  std::array<int, kNumProperties> labels{};
  // Diagnostics (dataset.json and the summary).
  int start_frame = 0;           // simulation frame recorded first
  bool touched = false;          // whether anything was touched before recording started
  double mean_normal_n = 0;      // mean noise-free normal force over taxels and recorded frames
  double contact_fraction = 0;   // fraction of taxel-frames in contact (noise-free)
  Vec3 centre_mm;                // object pose: centre in the palm frame
  Vec3 rotation_deg;             // drawn rotations (about x, z; tilt about y)
  bool flipped = false;          // turned 180 degrees about the palm normal
  Vec3 scale;                    // size jitter factors
  Pose object_pose;              // object frame -> palm frame (with `scale`, the placed object)
};

class GraspSimulator {
 public:
  // The hand must have 16 joints in the Allegro driver order (index, middle, ring, thumb).
  static Expected<GraspSimulator> Create(const HandKinematics& hand, const SkinLayout& skin,
                                         const SimOptions& options);

  Expected<TrialResult> Run(const GraspObject& object, int trial) const;

  // The contact model alone, for tests: the noise-free reading [u, v, n] of a taxel at `t`
  // against `object`, with no shear history.
  static std::array<double, 3> StaticReading(const PlacedTaxel& t, const PlacedObject& object);

 private:
  GraspSimulator(const HandKinematics& hand, const SkinLayout& skin, const SimOptions& options)
      : hand_(&hand), skin_(&skin), options_(options) {}
  const HandKinematics* hand_;
  const SkinLayout* skin_;
  SimOptions options_;
  struct Proxy {
    int link;
    Vec3 point;  // link frame
  };
  std::vector<Proxy> proxies_;
};

}  // namespace taxel::sim
