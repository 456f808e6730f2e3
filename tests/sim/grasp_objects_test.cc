// Signed distances of the object shapes at hand-worked points, and the objects' labels.
#include <gtest/gtest.h>

#include <cmath>

#include "sim/grasp_objects.h"

namespace taxel::sim {
namespace {

constexpr double kTol = 1e-12;

Shape Box(double hx, double hy, double hz, double r = 0) {
  Shape s;
  s.kind = ShapeKind::kBox;
  s.half = Vec3{hx, hy, hz};
  s.corner_radius = r;
  return s;
}

TEST(ShapeTest, BoxDistances) {
  const Shape box = Box(0.01, 0.02, 0.03);
  EXPECT_NEAR(box.Distance({0.02, 0, 0}), 0.01, kTol);        // in front of the +x face
  EXPECT_NEAR(box.Distance({0, -0.05, 0}), 0.03, kTol);       // beyond the -y face
  EXPECT_NEAR(box.Distance({0, 0, 0}), -0.01, kTol);          // centre: nearest face is x
  EXPECT_NEAR(box.Distance({0.005, 0, 0.025}), -0.005, kTol);  // inside, 5 mm from +x and +z
  EXPECT_NEAR(box.Distance({0.02, 0.03, 0}), std::sqrt(2) * 0.01, kTol);  // beyond an edge
  EXPECT_NEAR(box.Distance({0.02, 0.03, 0.04}), std::sqrt(3) * 0.01, kTol);  // beyond a corner
  EXPECT_NEAR(box.Distance({0.01, 0, 0}), 0, kTol);
  // Rounding keeps the faces and rounds the corners: 2 mm radius, corner point at 10 mm in
  // each axis from the rounding centre (0.008, 0.018, 0.028).
  const Shape round = Box(0.01, 0.02, 0.03, 0.002);
  EXPECT_NEAR(round.Distance({0.02, 0, 0}), 0.01, kTol);
  EXPECT_NEAR(round.Distance({0.018, 0.028, 0.038}), std::sqrt(3) * 0.01 - 0.002, kTol);
  EXPECT_NEAR(box.Support({1, 0, 0}), 0.01, kTol);
  EXPECT_NEAR(box.Support(Normalized({1, 1, 0})), (0.01 + 0.02) / std::sqrt(2), kTol);
}

TEST(ShapeTest, CylinderDistances) {
  Shape c;
  c.kind = ShapeKind::kCylinder;
  c.half = Vec3{0.05, 0.1, 0.05};  // radius 50 mm, length 200 mm along y
  EXPECT_NEAR(c.Distance({0.08, 0, 0}), 0.03, kTol);
  EXPECT_NEAR(c.Distance({0.03, 0.05, 0.04}), 0, kTol);  // on the side: 30-40-50
  EXPECT_NEAR(c.Distance({0, 0.15, 0}), 0.05, kTol);     // beyond the cap
  EXPECT_NEAR(c.Distance({0.06, 0.12, 0}), std::hypot(0.01, 0.02), kTol);  // beyond the rim
  EXPECT_NEAR(c.Distance({0.04, 0, 0}), -0.01, kTol);
  EXPECT_NEAR(c.Distance({0, 0.095, 0}), -0.005, kTol);  // nearer the cap than the side
  EXPECT_NEAR(c.Support({1, 0, 0}), 0.05, kTol);
  EXPECT_NEAR(c.Support({0, -1, 0}), 0.1, kTol);
}

TEST(ShapeTest, EllipsoidDistances) {
  Shape e;
  e.kind = ShapeKind::kEllipsoid;
  e.half = Vec3{0.03, 0.05, 0.04};
  // Exact on the axes.
  EXPECT_NEAR(e.Distance({0.05, 0, 0}), 0.02, kTol);
  EXPECT_NEAR(e.Distance({0, -0.03, 0}), -0.02, kTol);
  EXPECT_NEAR(e.Distance({0, 0, 0.04}), 0, kTol);
  // Zero on the surface, negative inside, positive outside.
  const Vec3 on{0.03 * std::cos(0.7), 0.05 * std::sin(0.7) * std::cos(0.3), 0.04 * std::sin(0.7) * std::sin(0.3)};
  EXPECT_NEAR(e.Distance(on), 0, 1e-12);
  EXPECT_LT(e.Distance(on * 0.9), 0);
  EXPECT_GT(e.Distance(on * 1.1), 0);
  EXPECT_NEAR(e.Support({0, 0, 1}), 0.04, kTol);
}

TEST(ShapeTest, TaperedTubeDistances) {
  Shape t;
  t.kind = ShapeKind::kTaperedTube;
  t.half = Vec3{0, 0.1, 0};
  t.end0_x = 0.02, t.end0_z = 0.02;  // round end at y = -0.1
  t.end1_x = 0.005, t.end1_z = 0.03;  // flat end at y = +0.1
  EXPECT_NEAR(t.Distance({0.03, 0, 0}), 0.03 - 0.0125, kTol);  // halfway: x semi-axis 12.5 mm
  EXPECT_NEAR(t.Distance({0, 0, 0.035}), 0.035 - 0.025, kTol);  // halfway: z semi-axis 25 mm
  EXPECT_NEAR(t.Distance({0, 0.12, 0}), 0.02, kTol);            // beyond the flat end
  EXPECT_LT(t.Distance({0, 0, 0}), 0);
  EXPECT_NEAR(t.Support({1, 0, 0}), 0.02, kTol);                 // widest in x at the round end
  EXPECT_NEAR(t.Support({0, 0, 1}), 0.03, kTol);                 // widest in z at the flat end
}

TEST(ObjectsTest, EightObjectsWithThePapersLabels) {
  const auto& objects = StandardObjects();
  ASSERT_EQ(objects.size(), 8u);
  // The HGCN paper's Table I (../shared/notes/hgcn-paper-tables.md).
  const std::pair<const char*, std::array<int, 5>> expected[] = {
      {"mayonnaise_tube", {0, 1, 0, 1, 1}},    {"saran_wrap_box", {1, 0, 0, 1, 0}},
      {"kitchen_paper_roll", {0, 1, 0, 1, 0}}, {"wallet", {1, 0, 1, 0, 0}},
      {"plastic_tube", {0, 1, 0, 1, 0}},       {"potato_chip_cylinder", {0, 1, 0, 1, 0}},
      {"sponge", {1, 0, 0, 1, 0}},             {"mango", {0, 1, 0, 1, 1}},
  };
  for (size_t i = 0; i < 8; ++i) {
    EXPECT_EQ(objects[i].name, expected[i].first);
    EXPECT_EQ(objects[i].labels, expected[i].second) << objects[i].name;
    // Irregular objects, and only they, have bumps.
    EXPECT_EQ(objects[i].bump_mm > 0, objects[i].labels[4] == 1) << objects[i].name;
    EXPECT_EQ(FindObject(objects[i].name), static_cast<int>(i));
  }
  EXPECT_EQ(FindObject("teapot"), -1);
  EXPECT_STREQ(kPropertyNames[0], "cuboidal");
  EXPECT_STREQ(kPropertyNames[4], "irregular");
}

TEST(ObjectsTest, PlacedObjectMovesTheShapeAndBumpsAreSmallAndFixed) {
  const GraspObject& wallet = StandardObjects()[FindObject("wallet")];
  // Turned 90 degrees about z and moved: its x face (7.5 mm from the centre) now faces +y.
  const Pose pose{RotZ(3.14159265358979323846 / 2), Vec3{0.1, 0.2, 0.3}};
  const PlacedObject placed(wallet, Vec3{1, 1, 1}, pose);
  EXPECT_NEAR(placed.Distance({0.1, 0.2 + 0.0075 + 0.004, 0.3}), 0.004, 1e-12);
  const Vec3 n = placed.Normal({0.1, 0.2 + 0.0085, 0.3});
  EXPECT_NEAR(n.y, 1, 1e-6);
  EXPECT_TRUE(placed.SurelyOutside({1, 1, 1}));
  EXPECT_FALSE(placed.SurelyOutside({0.1, 0.2, 0.3}));
  // Doubling the size along x doubles the x half-extent.
  const PlacedObject thick(wallet, Vec3{2, 1, 1}, pose);
  EXPECT_NEAR(thick.Distance({0.1, 0.2 + 0.015 + 0.004, 0.3}), 0.004, 1e-12);

  const GraspObject& mango = StandardObjects()[FindObject("mango")];
  const Bumps a = Bumps::Make(mango.name, 0.0015, 0.03), b = Bumps::Make(mango.name, 0.0015, 0.03);
  double sum_sq = 0;
  for (int i = 0; i < 1000; ++i) {
    const Vec3 p{0.001 * i, 0.0007 * i, -0.0003 * i};
    EXPECT_EQ(a.Value(p), b.Value(p));
    EXPECT_LE(std::fabs(a.Value(p)), 0.0015 * 4 + 1e-12);  // amplitude sqrt(2/8) * 8 at most
    sum_sq += a.Value(p) * a.Value(p);
  }
  EXPECT_GT(std::sqrt(sum_sq / 1000), 0.0003);  // really bumpy
  EXPECT_NE(Bumps::Make("sponge", 0.0015, 0.03).Value({0.01, 0, 0}), a.Value({0.01, 0, 0}));
}

}  // namespace
}  // namespace taxel::sim
