// The Allegro hand's kinematics, read from its JSON description (joints with parent, child,
// origin xyz and rpy, axis and limits; fixed tip joints; collision boxes), and forward
// kinematics: each child frame is the parent's, moved by the origin xyz, turned by
// Rz(yaw) Ry(pitch) Rx(roll), then by the joint angle about `axis` (in the child frame).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "sim/geometry.h"
#include "support/status.h"

namespace taxel::sim {

// The fingertip spheres of the hand's description (link_3/7/11/15_tip), radius in metres.
inline constexpr double kTipRadius = 0.012;

struct Box {
  Vec3 size;    // full edge lengths, metres
  Vec3 centre;  // in the link's frame
};

struct Link {
  std::string name;
  int parent = -1;          // link index; -1 for the root (palm_link)
  int joint = -1;           // index into joints() of the movable joint that places it, or -1
  Pose origin;              // fixed part of the transform from the parent: translation, rpy
  Vec3 axis{0, 0, 1};       // joint axis in the child frame (movable joints)
  std::optional<Box> box;   // collision box
  bool tip_sphere = false;  // a fingertip sphere of radius kTipRadius centred on the origin
};

struct Joint {
  std::string name;
  int link = -1;  // the child link it moves
  double lower = 0, upper = 0;
};

class HandKinematics {
 public:
  // Reads the JSON description; every error names the file and the field.
  static Expected<HandKinematics> Load(const std::string& path);
  static Expected<HandKinematics> Parse(const std::string& json_text, const std::string& name);

  const std::vector<Link>& links() const { return links_; }
  const std::vector<Joint>& joints() const { return joints_; }  // driver order 0..15
  int num_joints() const { return static_cast<int>(joints_.size()); }
  // Link index by name, or -1.
  int FindLink(const std::string& name) const;
  // Whether link `l` is `ancestor` or lies below it in the tree.
  bool IsDescendant(int l, int ancestor) const;

  // Pose of every link in the palm frame (the root's) at joint angles q (num_joints() values,
  // radians; limits are not applied here). `poses` is resized to links().size().
  void Forward(const std::vector<double>& q, std::vector<Pose>& poses) const;
  std::vector<Pose> Forward(const std::vector<double>& q) const {
    std::vector<Pose> poses;
    Forward(q, poses);
    return poses;
  }

 private:
  std::vector<Link> links_;  // parents before children
  std::vector<Joint> joints_;
};

}  // namespace taxel::sim
