// Forward kinematics of the Allegro hand and the skin attached to it, against hand-worked cases.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "sim/hand_kinematics.h"
#include "sim/skin_layout.h"
#include "tests/sim/sim_fixture.h"

namespace taxel::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

const SkinPatch& PatchNamed(const SkinLayout& skin, const std::string& name) {
  for (const SkinPatch& p : skin.patches()) {
    if (p.name == name) return p;
  }
  ADD_FAILURE() << "no patch " << name;
  return skin.patches()[0];
}

TEST(HandKinematicsTest, ReadsTheAllegroHand) {
  TAXEL_REQUIRE_HAND(data);
  const HandKinematics& hand = data->hand;
  ASSERT_EQ(hand.num_joints(), 16);
  EXPECT_EQ(hand.joints()[0].name, "joint_0.0");
  EXPECT_EQ(hand.joints()[15].name, "joint_15.0");
  EXPECT_DOUBLE_EQ(hand.joints()[12].lower, 0.263);
  EXPECT_EQ(hand.links().size(), 1u + 16u + 4u);  // palm, 16 jointed links, 4 tips
  // "links 4-7 and 8-11 have the boxes of links 0-3"
  const Link& link5 = hand.links()[hand.FindLink("link_5")];
  ASSERT_TRUE(link5.box.has_value());
  EXPECT_DOUBLE_EQ(link5.box->size.z, 0.054);
  EXPECT_TRUE(hand.links()[hand.FindLink("link_7_tip")].tip_sphere);
  EXPECT_TRUE(hand.IsDescendant(hand.FindLink("link_3_tip"), hand.FindLink("link_1")));
  EXPECT_FALSE(hand.IsDescendant(hand.FindLink("link_7"), hand.FindLink("link_1")));
}

// Zero pose, middle finger: joints 4 and 5 have no fixed rotation, so link_5 sits at
// z = 0.0007 + 0.0164 and link_7_tip 0.054 + 0.0384 + 0.0267 above it, all on the z axis.
TEST(HandKinematicsTest, ZeroPoseByHand) {
  TAXEL_REQUIRE_HAND(data);
  const HandKinematics& hand = data->hand;
  const std::vector<Pose> poses = hand.Forward(std::vector<double>(16, 0.0));
  const Vec3 link5 = poses[hand.FindLink("link_5")].t;
  EXPECT_NEAR(link5.x, 0, 1e-12);
  EXPECT_NEAR(link5.y, 0, 1e-12);
  EXPECT_NEAR(link5.z, 0.0171, 1e-12);
  const Vec3 tip = poses[hand.FindLink("link_7_tip")].t;
  EXPECT_NEAR(tip.z, 0.0171 + 0.054 + 0.0384 + 0.0267, 1e-12);
  // Index finger: rolled by -0.08726646 rad about x at (0, 0.0435, -0.001542); its link_1 is
  // 0.0164 along the rolled z: y = 0.0435 + 0.0164 sin(0.0873), z = -0.001542 + 0.0164 cos(0.0873).
  const Vec3 link1 = poses[hand.FindLink("link_1")].t;
  EXPECT_NEAR(link1.y, 0.0435 + 0.0164 * std::sin(0.08726646255), 1e-12);
  EXPECT_NEAR(link1.z, -0.001542 + 0.0164 * std::cos(0.08726646255), 1e-12);
}

// The sensor file was made by the same forward kinematics (rounded to 1 um): every taxel, moved
// into its link's frame, lies on its face, and the zero pose gives the file's positions back.
TEST(SkinLayoutTest, ZeroPoseReproducesTheSensorFile) {
  TAXEL_REQUIRE_HAND(data);
  const SkinLayout& skin = data->skin;
  ASSERT_EQ(skin.num_taxels(), 384u);
  ASSERT_EQ(skin.patches().size(), 22u);
  EXPECT_LT(skin.max_placement_error(), 2e-6);
  std::vector<PlacedTaxel> placed;
  skin.Place(data->hand.Forward(std::vector<double>(16, 0.0)), placed);
  for (size_t t = 0; t < 384; ++t) {
    for (int a = 0; a < 3; ++a) {
      ASSERT_NEAR(placed[t].position[a], data->sensor.positions[t][a], 1e-6) << "taxel " << t << " axis " << a;
    }
    // Frames are orthonormal and right-handed.
    EXPECT_NEAR(Norm(placed[t].normal), 1, 1e-12);
    EXPECT_NEAR(Dot(placed[t].u, placed[t].normal), 0, 1e-12);
    EXPECT_NEAR(Norm(Cross(placed[t].u, placed[t].v) - placed[t].normal), 0, 1e-12);
  }
  // Palm patches face +x at x = 11.1 mm; tip taxels are 12 mm from their sphere's centre.
  const SkinPatch& palm = PatchNamed(skin, "palm_4");
  EXPECT_EQ(palm.link, data->hand.FindLink("palm_link"));
  for (uint32_t t : palm.taxels) {
    EXPECT_NEAR(placed[t].position.x, 0.0111, 1e-9);
    EXPECT_NEAR(placed[t].normal.x, 1, 1e-12);
  }
  const SkinPatch& tip = PatchNamed(skin, "index_tip");
  EXPECT_EQ(tip.link, data->hand.FindLink("link_3_tip"));
  for (uint32_t t : tip.taxels) EXPECT_NEAR(Norm(skin.taxels()[t].position), kTipRadius, 1e-12);
}

// 90 degrees of flexion at joint 5 (middle finger, axis y at z = 0.0171): Ry(90) maps a point
// (x, y, z) of link_5's frame to (z, y, -x), so a middle_proximal taxel at zero-pose palm
// position (0.0098, y0, z0) goes to (z0 - 0.0171, y0, 0.0171 - 0.0098), and its +x normal
// turns to -z (a positive flexion turns the link's +z towards +x).
TEST(SkinLayoutTest, NinetyDegreeFlexionByHand) {
  TAXEL_REQUIRE_HAND(data);
  std::vector<double> q(16, 0.0);
  q[5] = kPi / 2;
  std::vector<PlacedTaxel> placed;
  data->skin.Place(data->hand.Forward(q), placed);
  const SkinPatch& patch = PatchNamed(data->skin, "middle_proximal");
  ASSERT_EQ(patch.link, data->hand.FindLink("link_5"));
  for (uint32_t t : patch.taxels) {
    const auto& p0 = data->sensor.positions[t];
    EXPECT_NEAR(p0[0], 0.0098, 1e-6);
    EXPECT_NEAR(placed[t].position.x, p0[2] - 0.0171, 1.5e-6) << "taxel " << t;
    EXPECT_NEAR(placed[t].position.y, p0[1], 1.5e-6) << "taxel " << t;
    EXPECT_NEAR(placed[t].position.z, 0.0171 - 0.0098, 1.5e-6) << "taxel " << t;
    EXPECT_NEAR(placed[t].normal.z, -1, 1e-12);
  }
  // Patches of other fingers and of the palm do not move.
  std::vector<PlacedTaxel> zero;
  data->skin.Place(data->hand.Forward(std::vector<double>(16, 0.0)), zero);
  for (uint32_t t : PatchNamed(data->skin, "index_tip").taxels) EXPECT_EQ(placed[t].position.z, zero[t].position.z);
}

TEST(SkinLayoutTest, PatchNamesGiveTheirLinks) {
  EXPECT_EQ(*PatchLinkName("index_tip"), "link_3_tip");
  EXPECT_EQ(*PatchLinkName("thumb_tip"), "link_15_tip");
  EXPECT_EQ(*PatchLinkName("ring_middle"), "link_10");
  EXPECT_EQ(*PatchLinkName("thumb_proximal"), "link_14");
  EXPECT_EQ(*PatchLinkName("thumb_distal"), "link_15");
  EXPECT_EQ(*PatchLinkName("palm_6"), "palm_link");
  auto bad = PatchLinkName("thumb_middle");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("thumb_middle"), std::string::npos);
}

TEST(HandKinematicsTest, RefusesBadFilesWithAStatus) {
  auto not_json = HandKinematics::Parse("{", "hand.json");
  ASSERT_FALSE(not_json.ok());
  EXPECT_NE(not_json.status().message().find("hand.json"), std::string::npos);
  auto no_joints = HandKinematics::Parse("{}", "hand.json");
  ASSERT_FALSE(no_joints.ok());
  EXPECT_NE(no_joints.status().message().find("'joints'"), std::string::npos);
  auto bad_parent = HandKinematics::Parse(
      R"({"joints": [{"name": "j", "parent": "nowhere", "child": "a", "xyz": [0, 0, 0], "axis": [0, 0, 1],
          "lower": 0, "upper": 1}]})",
      "hand.json");
  ASSERT_FALSE(bad_parent.ok());
  EXPECT_NE(bad_parent.status().message().find("nowhere"), std::string::npos);
  auto bad_xyz = HandKinematics::Parse(
      R"({"joints": [{"name": "j", "parent": "palm_link", "child": "a", "xyz": [0, "x", 0], "axis": [0, 0, 1],
          "lower": 0, "upper": 1}]})",
      "hand.json");
  ASSERT_FALSE(bad_xyz.ok());
  EXPECT_NE(bad_xyz.status().message().find("'xyz'"), std::string::npos);
}

TEST(SkinLayoutTest, RefusesASensorThatDoesNotFitTheHand) {
  TAXEL_REQUIRE_HAND(data);
  ir::Sensor moved = data->sensor;
  moved.positions[0][0] += 0.002;  // 2 mm off the index tip's sphere
  auto skin = SkinLayout::Build(moved, data->hand);
  ASSERT_FALSE(skin.ok());
  EXPECT_NE(skin.status().message().find("taxel 0"), std::string::npos) << skin.status().message();
  EXPECT_NE(skin.status().message().find("tip sphere"), std::string::npos) << skin.status().message();
}

}  // namespace
}  // namespace taxel::sim
