// The grasp simulator: contact physics, what noise-free readings are, determinism, joint limits.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "sim/grasp_simulator.h"
#include "tests/sim/sim_fixture.h"

namespace taxel::sim {
namespace {

SimOptions Quiet(int frames) {
  SimOptions o;
  o.frames = frames;
  o.noise = NoiseOptions{0, 0, 0, 0, 0};
  return o;
}

const GraspObject& Object(const char* name) { return StandardObjects()[FindObject(name)]; }

// A taxel facing +x at the origin, pressed by a box whose -x face is at x = -depth.
PlacedTaxel FlatTaxel() { return PlacedTaxel{Vec3{0, 0, 0}, Vec3{1, 0, 0}, Vec3{0, 0, 1}, Vec3{0, -1, 0}}; }
PlacedObject BoxAt(double depth) {
  const GraspObject& wallet = Object("wallet");  // 15 mm thick along x
  return PlacedObject(wallet, Vec3{1, 1, 1}, Pose{Mat3::Identity(), Vec3{0.0075 - depth, 0, 0}});
}

TEST(ContactTest, NoContactReadsZeroAndDeeperPressesHarder) {
  const auto free = GraspSimulator::StaticReading(FlatTaxel(), BoxAt(-0.001));  // 1 mm away
  EXPECT_EQ(free[0], 0);
  EXPECT_EQ(free[1], 0);
  EXPECT_EQ(free[2], 0);
  const double k = Object("wallet").stiffness;
  double previous = 0;
  for (double depth : {0.0002, 0.0005, 0.001, 0.002}) {
    const auto r = GraspSimulator::StaticReading(FlatTaxel(), BoxAt(depth));
    EXPECT_NEAR(r[2], k * std::pow(depth, 1.5), 1e-9 * k) << depth;  // Hertz-like, pressing: positive
    EXPECT_NEAR(r[0], 0, 1e-9);  // face-on: no shear
    EXPECT_NEAR(r[1], 0, 1e-9);
    EXPECT_GT(r[2], previous);
    previous = r[2];
  }
  // A softer object gives less force at the same depth.
  const PlacedObject sponge(Object("sponge"), Vec3{1, 1, 1}, Pose{Mat3::Identity(), Vec3{0.015 - 0.001, 0, 0}});
  EXPECT_LT(GraspSimulator::StaticReading(FlatTaxel(), sponge)[2],
            GraspSimulator::StaticReading(FlatTaxel(), BoxAt(0.001))[2]);
}

TEST(SimulatorTest, RefusesBadOptions) {
  TAXEL_REQUIRE_HAND(data);
  SimOptions o;
  o.frames = 0;
  auto sim = GraspSimulator::Create(data->hand, data->skin, o);
  ASSERT_FALSE(sim.ok());
  EXPECT_NE(sim.status().message().find("frames"), std::string::npos);
  o = SimOptions{};
  o.noise.noise_n = -1;
  EXPECT_FALSE(GraspSimulator::Create(data->hand, data->skin, o).ok());
  o = SimOptions{};
  o.pose.gap_max_mm = o.pose.gap_min_mm - 1;
  EXPECT_FALSE(GraspSimulator::Create(data->hand, data->skin, o).ok());
  o = SimOptions{};
  o.grasp.spread = std::nan("");
  EXPECT_FALSE(GraspSimulator::Create(data->hand, data->skin, o).ok());
}

// With noise, offsets and drift off and no spread, a taxel outside the object reads exactly 0
// and one inside reads a positive normal force; recorded positions are forward kinematics of
// the recorded joints, which stay within their limits.
TEST(SimulatorTest, NoiseFreeReadingsAreContactOnly) {
  TAXEL_REQUIRE_HAND(data);
  SimOptions o = Quiet(40);
  o.grasp.spread = 0;
  auto sim = GraspSimulator::Create(data->hand, data->skin, o);
  ASSERT_TRUE(sim.ok()) << sim.status().message();
  for (const char* name : {"potato_chip_cylinder", "wallet"}) {
    const GraspObject& object = Object(name);
    auto r = sim->Run(object, 0);
    ASSERT_TRUE(r.ok()) << r.status().message();
    EXPECT_TRUE(r->touched);
    EXPECT_GT(r->contact_fraction, 0);
    const PlacedObject placed(object, r->scale, r->object_pose);
    int touching = 0;
    for (int f = 0; f < r->frames; ++f) {
      std::vector<double> q(16);
      for (int k = 0; k < 16; ++k) {
        q[k] = r->joints[f * 16 + k];
        EXPECT_GE(q[k], data->hand.joints()[k].lower - 1e-6);
        EXPECT_LE(q[k], data->hand.joints()[k].upper + 1e-6);
      }
      std::vector<PlacedTaxel> placed_taxels;
      data->skin.Place(data->hand.Forward(q), placed_taxels);
      for (int t = 0; t < 384; ++t) {
        const size_t at = (static_cast<size_t>(f) * 384 + t) * 3;
        const Vec3 p{r->positions[at], r->positions[at + 1], r->positions[at + 2]};
        EXPECT_NEAR(Norm(p - placed_taxels[t].position), 0, 1e-6);
        const double distance = placed.Distance(placed_taxels[t].position);
        if (distance > 1e-6) {
          ASSERT_EQ(r->tactile[at], 0.f) << name << " frame " << f << " taxel " << t;
          ASSERT_EQ(r->tactile[at + 1], 0.f);
          ASSERT_EQ(r->tactile[at + 2], 0.f);
        } else if (distance < -1e-4) {
          EXPECT_GT(r->tactile[at + 2], 0.f) << name << " frame " << f << " taxel " << t;
          ++touching;
        }
      }
    }
    EXPECT_GT(touching, 0) << name;
    // Recording starts at the first contact: something touches in frame 0.
    float first = 0;
    for (int t = 0; t < 384; ++t) first = std::max(first, r->tactile[t * 3 + 2]);
    EXPECT_GT(first, 0.f) << name;
  }
}

// Offsets only: every untouched taxel reads its patch's offset, the same in every frame.
TEST(SimulatorTest, UntouchedTaxelsReadTheirOffsets) {
  TAXEL_REQUIRE_HAND(data);
  SimOptions o = Quiet(20);
  o.noise.patch_offset_n = 0.1;
  o.grasp.spread = 0;
  auto sim = GraspSimulator::Create(data->hand, data->skin, o);
  ASSERT_TRUE(sim.ok());
  const GraspObject& object = Object("plastic_tube");
  auto r = sim->Run(object, 1);
  ASSERT_TRUE(r.ok());
  const PlacedObject placed(object, r->scale, r->object_pose);
  std::vector<std::array<float, 3>> offset(22);
  std::vector<bool> seen(22, false);
  int compared = 0;
  for (int f = 0; f < r->frames; ++f) {
    for (int t = 0; t < 384; ++t) {
      const size_t at = (static_cast<size_t>(f) * 384 + t) * 3;
      if (placed.Distance({r->positions[at], r->positions[at + 1], r->positions[at + 2]}) < 1e-4) continue;
      const int patch = data->skin.taxels()[t].patch;
      const std::array<float, 3> value{r->tactile[at], r->tactile[at + 1], r->tactile[at + 2]};
      if (!seen[patch]) {
        seen[patch] = true;
        offset[patch] = value;
        EXPECT_NE(value[2], 0.f);
      } else {
        ASSERT_EQ(value, offset[patch]) << "frame " << f << " taxel " << t;
        ++compared;
      }
    }
  }
  EXPECT_GT(compared, 1000);
}

TEST(SimulatorTest, DeterministicFromSeedObjectAndTrial) {
  TAXEL_REQUIRE_HAND(data);
  SimOptions o;
  o.frames = 12;
  auto a = GraspSimulator::Create(data->hand, data->skin, o);
  o.seed = 1;
  auto b = GraspSimulator::Create(data->hand, data->skin, o);
  ASSERT_TRUE(a.ok() && b.ok());
  const GraspObject& mango = Object("mango");
  auto r1 = a->Run(mango, 3), r2 = a->Run(mango, 3), r3 = b->Run(mango, 3), r4 = a->Run(mango, 4);
  ASSERT_TRUE(r1.ok() && r2.ok() && r3.ok() && r4.ok());
  EXPECT_EQ(r1->tactile, r2->tactile);
  EXPECT_EQ(r1->positions, r2->positions);
  EXPECT_EQ(r1->joints, r2->joints);
  EXPECT_NE(r1->tactile, r3->tactile);  // another seed
  EXPECT_NE(r1->tactile, r4->tactile);  // another trial
  EXPECT_NE(r1->centre_mm.y, r4->centre_mm.y);
}

// The grasp depends on the object: the index finger's proximal joint closes far less on the
// 110 mm kitchen roll than on the 30 mm plastic tube.
TEST(SimulatorTest, JointAnglesFollowTheObjectsSize) {
  TAXEL_REQUIRE_HAND(data);
  auto sim = GraspSimulator::Create(data->hand, data->skin, Quiet(30));
  ASSERT_TRUE(sim.ok());
  auto mean_q1 = [&](const char* name) {
    double sum = 0;
    for (int trial = 0; trial < 3; ++trial) {
      auto r = sim->Run(Object(name), trial);
      EXPECT_TRUE(r.ok());
      sum += r->joints[(r->frames - 1) * 16 + 1];
    }
    return sum / 3;
  };
  EXPECT_LT(mean_q1("kitchen_paper_roll") + 0.3, mean_q1("plastic_tube"));
}

TEST(SimulatorTest, EveryObjectIsTouchedAndLabelled) {
  TAXEL_REQUIRE_HAND(data);
  auto sim = GraspSimulator::Create(data->hand, data->skin, SimOptions{});
  ASSERT_TRUE(sim.ok());
  for (const GraspObject& object : StandardObjects()) {
    SimOptions o;
    o.frames = 5;
    auto short_sim = GraspSimulator::Create(data->hand, data->skin, o);
    auto r = short_sim->Run(object, 0);
    ASSERT_TRUE(r.ok()) << r.status().message();
    EXPECT_TRUE(r->touched) << object.name;
    EXPECT_EQ(r->labels, object.labels);
    EXPECT_EQ(r->tactile.size(), 5u * 384 * 3);
    EXPECT_EQ(r->joints.size(), 5u * 16);
    for (float v : r->tactile) ASSERT_TRUE(std::isfinite(v));
  }
}

}  // namespace
}  // namespace taxel::sim
