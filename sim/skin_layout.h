// The uSkin layout attached to the hand: every taxel of the sensor file on its link, with its
// position and its frame (u, v, n) in that link's frame, so that forward kinematics at any
// joint pose moves it.
//
// Which link a patch is on follows from its name, as the sensor file's header states:
// *_tip on the fingertip spheres link_3/7/11/15_tip; index/middle/ring _proximal, _middle,
// _distal on the +x face of link_1/2/3, 5/6/7, 9/10/11; thumb_proximal and thumb_distal on
// link_14 and link_15; palm_0..6 on the palm's +x face. Each taxel's zero-pose position (palm
// frame) is taken into its link's frame by the zero-pose forward kinematics and put exactly on
// the face (flat patches: the collision box's +x face, normal +x) or the tip sphere (normal from
// the sphere's centre); a taxel further than 0.5 mm from its face is refused, since the sensor
// file and the kinematics would then disagree.
//
// Taxel frame: n the outward normal; u along the patch's rows (towards the next row), made
// tangent; v = n x u. Readings are [u, v, n] components.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ir/model.h"
#include "sim/geometry.h"
#include "sim/hand_kinematics.h"
#include "support/status.h"

namespace taxel::sim {

struct SkinTaxel {
  int link = -1;
  int patch = -1;
  int row = 0, col = 0;
  Vec3 position, normal, u, v;  // in the link's frame
};

struct SkinPatch {
  std::string name;
  int link = -1;
  int rows = 0, cols = 0;
  bool tip = false;
  std::vector<uint32_t> taxels;  // row-major
};

// A taxel's position and frame in the palm frame at one joint pose.
struct PlacedTaxel {
  Vec3 position, normal, u, v;
};

// The link a patch lies on, from the patch's name (see above); an error for an unknown name.
Expected<std::string> PatchLinkName(const std::string& patch_name);

// Reads a sensor file (text-format taxel Sensor, e.g. models/allegro_hand_uskin.sensor.pbtxt)
// through taxel's model import, as a model's `sensor_file:` is read.
Expected<ir::Sensor> LoadSensorFile(const std::string& path);

class SkinLayout {
 public:
  static Expected<SkinLayout> Build(const ir::Sensor& sensor, const HandKinematics& hand);

  const std::vector<SkinTaxel>& taxels() const { return taxels_; }
  const std::vector<SkinPatch>& patches() const { return patches_; }
  size_t num_taxels() const { return taxels_.size(); }
  // Up to 4 grid neighbours of taxel i inside its patch.
  const std::vector<uint32_t>& neighbours(size_t i) const { return neighbours_[i]; }
  // Largest distance (metres) by which a sensor-file position was moved onto its face.
  double max_placement_error() const { return max_placement_error_; }

  // Every taxel in the palm frame, from link poses (HandKinematics::Forward). `out` is resized.
  void Place(const std::vector<Pose>& link_poses, std::vector<PlacedTaxel>& out) const;

 private:
  std::vector<SkinTaxel> taxels_;
  std::vector<SkinPatch> patches_;
  std::vector<std::vector<uint32_t>> neighbours_;
  double max_placement_error_ = 0;
};

}  // namespace taxel::sim
