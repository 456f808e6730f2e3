// The 8 objects of the HGCN paper's Table I as signed-distance shapes, with the paper's 5
// binary geometric properties (cuboidal, curved, flat, non_flat, irregular).
//
// Every object is described in its own frame: x its thickness (the axis that faces the palm),
// y its long axis (across the palm, so the fingers wrap around it), z the rest (along the
// fingers). Sizes are approximate (the paper gives none): see StandardObjects().
// Irregular objects get surface bumps: a smooth deterministic noise (a sum of plane waves,
// fixed per object name) added to the distance.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "sim/geometry.h"

namespace taxel::sim {

inline constexpr int kNumProperties = 5;
inline constexpr std::array<const char*, kNumProperties> kPropertyNames = {
    "cuboidal", "curved", "flat", "non_flat", "irregular"};

enum class ShapeKind { kBox, kCylinder, kEllipsoid, kTaperedTube };

// A primitive in the object frame (metres). Distance() is negative inside: exact for the box
// and the cylinder, a first-order estimate (exact on the axes) for ellipsoids and the tube.
struct Shape {
  ShapeKind kind = ShapeKind::kBox;
  // Box: half extents (rounded by corner_radius inside them). Cylinder: (radius, half length,
  // radius), axis y. Ellipsoid: semi-axes. Tube: (unused, half length, unused).
  Vec3 half;
  double corner_radius = 0;
  // Tapered tube along y: elliptic cross-section with semi-axes (x, z) going linearly from
  // end0 at y = -half.y to end1 at y = +half.y.
  double end0_x = 0, end0_z = 0, end1_x = 0, end1_z = 0;

  double Distance(const Vec3& p) const;
  // max over the shape's points of p . d (d a unit vector in the object frame).
  double Support(const Vec3& d) const;
  Shape Scaled(const Vec3& factor) const;  // per-axis scale of the object frame
};

// Surface bumps: amplitude * sqrt(2 / K) * sum_k sin(w_k . p + phase_k), RMS `amplitude`.
struct Bumps {
  static constexpr int kWaves = 8;
  double amplitude = 0;  // metres (RMS); 0: smooth
  std::array<Vec3, kWaves> wave;
  std::array<double, kWaves> phase{};

  static Bumps Make(const std::string& object_name, double amplitude, double wavelength);
  double Value(const Vec3& p) const;
};

struct GraspObject {
  std::string name;
  std::array<int, kNumProperties> labels{};
  std::string shape_text;        // what the shape is, for dataset.json
  std::vector<double> size_mm;   // its nominal dimensions, as listed in dataset.json
  Shape shape;
  double stiffness = 0;          // Hertz-like k of F = k d^1.5 (N / m^1.5)
  double friction = 0;           // Coulomb coefficient mu
  double bump_mm = 0;            // RMS bump height
  double bump_wavelength_mm = 0;
};

// The 8 objects, in the paper's order.
const std::vector<GraspObject>& StandardObjects();
// Index into StandardObjects(), or -1.
int FindObject(const std::string& name);

// One trial's object: a scaled shape with its bumps at a pose in the palm frame.
class PlacedObject {
 public:
  PlacedObject(const GraspObject& object, const Vec3& scale, const Pose& pose);

  // Signed distance of a palm-frame point (negative inside).
  double Distance(const Vec3& p) const { return LocalDistance(to_local_.Apply(p)); }
  // Outward unit normal (the distance's gradient) at a palm-frame point.
  Vec3 Normal(const Vec3& p) const;
  // Whether a palm-frame point is surely outside (further than the bounding sphere).
  bool SurelyOutside(const Vec3& p) const {
    const Vec3 d = p - pose_.t;
    return Dot(d, d) > bound_sq_;
  }
  const Shape& shape() const { return shape_; }
  const Pose& pose() const { return pose_; }
  double stiffness() const { return stiffness_; }
  double friction() const { return friction_; }

 private:
  double LocalDistance(const Vec3& q) const {
    const double d = shape_.Distance(q);
    return bumps_.amplitude > 0 ? d - bumps_.Value(q) : d;
  }
  Shape shape_;
  Bumps bumps_;
  Pose pose_, to_local_;
  double stiffness_, friction_;
  double bound_sq_;
};

}  // namespace taxel::sim
