#include "sim/grasp_objects.h"

#include <algorithm>
#include <cmath>

#include "sim/random.h"

namespace taxel::sim {
namespace {

double Length2(double a, double b) { return std::sqrt(a * a + b * b); }

// Distance to the ellipse x^2/a^2 + z^2/b^2 = 1 (first-order estimate, exact on the axes).
double EllipseDistance(double x, double z, double a, double b) {
  const double k0 = Length2(x / a, z / b);
  const double k1 = Length2(x / (a * a), z / (b * b));
  if (k1 == 0) return -std::min(a, b);
  return k0 * (k0 - 1) / k1;
}

// A 2-D side distance combined with a cap distance along the axis, as for a capped cylinder.
double Capped(double side, double cap) {
  return std::min(std::max(side, cap), 0.0) + Length2(std::max(side, 0.0), std::max(cap, 0.0));
}

}  // namespace

double Shape::Distance(const Vec3& p) const {
  switch (kind) {
    case ShapeKind::kBox: {
      const double r = corner_radius;
      const Vec3 q{std::fabs(p.x) - (half.x - r), std::fabs(p.y) - (half.y - r),
                   std::fabs(p.z) - (half.z - r)};
      const Vec3 outside{std::max(q.x, 0.0), std::max(q.y, 0.0), std::max(q.z, 0.0)};
      return Norm(outside) + std::min(std::max(q.x, std::max(q.y, q.z)), 0.0) - r;
    }
    case ShapeKind::kCylinder:
      return Capped(Length2(p.x, p.z) - half.x, std::fabs(p.y) - half.y);
    case ShapeKind::kEllipsoid: {
      const Vec3 a{p.x / half.x, p.y / half.y, p.z / half.z};
      const Vec3 b{a.x / half.x, a.y / half.y, a.z / half.z};
      const double k0 = Norm(a), k1 = Norm(b);
      if (k1 == 0) return -std::min(half.x, std::min(half.y, half.z));
      return k0 * (k0 - 1) / k1;
    }
    case ShapeKind::kTaperedTube: {
      const double t = std::clamp((p.y + half.y) / (2 * half.y), 0.0, 1.0);
      const double a = end0_x + t * (end1_x - end0_x);
      const double b = end0_z + t * (end1_z - end0_z);
      return Capped(EllipseDistance(p.x, p.z, a, b), std::fabs(p.y) - half.y);
    }
  }
  return 0;
}

double Shape::Support(const Vec3& d) const {
  switch (kind) {
    case ShapeKind::kBox:
      return half.x * std::fabs(d.x) + half.y * std::fabs(d.y) + half.z * std::fabs(d.z);
    case ShapeKind::kCylinder:
      return half.x * Length2(d.x, d.z) + half.y * std::fabs(d.y);
    case ShapeKind::kEllipsoid:
      return Norm(Vec3{half.x * d.x, half.y * d.y, half.z * d.z});
    case ShapeKind::kTaperedTube:
      // Each slice's support is convex in y, so the largest is at an end.
      return std::max(-half.y * d.y + Length2(end0_x * d.x, end0_z * d.z),
                      half.y * d.y + Length2(end1_x * d.x, end1_z * d.z));
  }
  return 0;
}

Shape Shape::Scaled(const Vec3& f) const {
  Shape s = *this;
  s.half = Vec3{half.x * f.x, half.y * f.y, half.z * f.z};
  s.corner_radius = corner_radius * std::min(f.x, std::min(f.y, f.z));
  s.end0_x *= f.x, s.end1_x *= f.x, s.end0_z *= f.z, s.end1_z *= f.z;
  return s;
}

Bumps Bumps::Make(const std::string& object_name, double amplitude, double wavelength) {
  Bumps bumps;
  bumps.amplitude = amplitude;
  Rng rng(MixKeys(0x6275u, HashName(object_name)));  // fixed per object, whatever the seed
  for (int k = 0; k < kWaves; ++k) {
    Vec3 dir;
    do {
      dir = Vec3{rng.Normal(), rng.Normal(), rng.Normal()};
    } while (Norm(dir) < 1e-3);
    const double length = wavelength * rng.Uniform(0.7, 1.3);
    bumps.wave[k] = Normalized(dir) * (6.283185307179586 / length);
    bumps.phase[k] = rng.Uniform(0, 6.283185307179586);
  }
  return bumps;
}

double Bumps::Value(const Vec3& p) const {
  double sum = 0;
  for (int k = 0; k < kWaves; ++k) sum += std::sin(Dot(wave[k], p) + phase[k]);
  return amplitude * std::sqrt(2.0 / kWaves) * sum;
}

const std::vector<GraspObject>& StandardObjects() {
  static const std::vector<GraspObject> objects = [] {
    auto box = [](double x, double y, double z, double r) {
      Shape s;
      s.kind = ShapeKind::kBox;
      s.half = Vec3{x / 2e3, y / 2e3, z / 2e3};
      s.corner_radius = r / 1e3;
      return s;
    };
    auto cylinder = [](double radius, double length) {
      Shape s;
      s.kind = ShapeKind::kCylinder;
      s.half = Vec3{radius / 1e3, length / 2e3, radius / 1e3};
      return s;
    };
    Shape tube;
    tube.kind = ShapeKind::kTaperedTube;
    tube.half = Vec3{0, 0.180 / 2, 0};
    tube.end0_x = 0.025, tube.end0_z = 0.025;  // round at the cap
    tube.end1_x = 0.006, tube.end1_z = 0.030;  // flattened at the crimped end
    Shape mango;
    mango.kind = ShapeKind::kEllipsoid;
    mango.half = Vec3{0.070 / 2, 0.110 / 2, 0.075 / 2};

    // name, labels (cuboidal, curved, flat, non_flat, irregular) as the HGCN paper's Table I gives
    // them, shape, sizes, stiffness, friction, bumps (RMS, wavelength). Only the irregular objects
    // have bumps; the sponge is told apart by its softness.
    std::vector<GraspObject> list = {
        {"mayonnaise_tube", {0, 1, 0, 1, 1},
         "tapered tube: elliptic section from 50 x 50 mm (cap end) to 12 x 60 mm (crimped end) "
         "over 180 mm, with bumps (a squeezed, half-empty tube)",
         {180, 60, 50}, tube, 1.2e4, 0.6, 1.5, 25},
        {"saran_wrap_box", {1, 0, 0, 1, 0}, "box 300 x 45 x 45 mm, 2 mm corner radius",
         {300, 45, 45}, box(45, 300, 45, 2), 2.5e4, 0.45, 0, 0},
        {"kitchen_paper_roll", {0, 1, 0, 1, 0}, "cylinder radius 55 mm, length 240 mm",
         {240, 110, 110}, cylinder(55, 240), 8e3, 0.6, 0, 0},
        {"wallet", {1, 0, 1, 0, 0}, "box 110 x 90 x 15 mm, 3 mm corner radius",
         {110, 90, 15}, box(15, 110, 90, 3), 1.5e4, 0.5, 0, 0},
        {"plastic_tube", {0, 1, 0, 1, 0}, "cylinder radius 15 mm, length 200 mm",
         {200, 30, 30}, cylinder(15, 200), 3e4, 0.35, 0, 0},
        {"potato_chip_cylinder", {0, 1, 0, 1, 0}, "cylinder radius 38 mm, length 230 mm",
         {230, 76, 76}, cylinder(38, 230), 2e4, 0.4, 0, 0},
        {"sponge", {1, 0, 0, 1, 0}, "box 95 x 65 x 30 mm, 3 mm corner radius; soft",
         {95, 65, 30}, box(30, 95, 65, 3), 3e3, 0.8, 0, 0},
        {"mango", {0, 1, 0, 1, 1}, "ellipsoid 110 x 75 x 70 mm (replica), with bumps",
         {110, 75, 70}, mango, 2.5e4, 0.5, 1.5, 30},
    };
    return list;
  }();
  return objects;
}

int FindObject(const std::string& name) {
  const auto& objects = StandardObjects();
  for (size_t i = 0; i < objects.size(); ++i) {
    if (objects[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

PlacedObject::PlacedObject(const GraspObject& object, const Vec3& scale, const Pose& pose)
    : shape_(object.shape.Scaled(scale)),
      bumps_(Bumps::Make(object.name, object.bump_mm / 1e3, std::max(object.bump_wavelength_mm, 1.0) / 1e3)),
      pose_(pose),
      to_local_(pose.Inverse()),
      stiffness_(object.stiffness),
      friction_(object.friction) {
  const Vec3& h = shape_.half;
  double radius = 0;
  if (shape_.kind == ShapeKind::kTaperedTube) {
    radius = Norm(Vec3{std::max(shape_.end0_x, shape_.end1_x), h.y,
                       std::max(shape_.end0_z, shape_.end1_z)});
  } else {
    radius = Norm(h);
  }
  radius += 4 * bumps_.amplitude + 1e-3;
  bound_sq_ = radius * radius;
}

Vec3 PlacedObject::Normal(const Vec3& p) const {
  const Vec3 q = to_local_.Apply(p);
  constexpr double h = 1e-4;
  const Vec3 g{LocalDistance(q + Vec3{h, 0, 0}) - LocalDistance(q - Vec3{h, 0, 0}),
               LocalDistance(q + Vec3{0, h, 0}) - LocalDistance(q - Vec3{0, h, 0}),
               LocalDistance(q + Vec3{0, 0, h}) - LocalDistance(q - Vec3{0, 0, h})};
  return pose_.Rotate(Normalized(g));
}

}  // namespace taxel::sim
