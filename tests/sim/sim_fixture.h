// What the simulator tests share: the hand's kinematics (from the shared reference folder, or
// the test skips) and the project's uSkin sensor file, loaded once per test binary.
#pragma once

#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "sim/hand_kinematics.h"
#include "sim/skin_layout.h"
#include "tests/test_paths.h"

namespace taxel::testing {

inline std::string KinematicsPath() { return SharedDir() + "/sensors/allegro_hand_v4_right.json"; }
inline std::string SensorPath() { return ModelPath("allegro_hand_uskin.sensor.pbtxt"); }

struct HandFixtureData {
  sim::HandKinematics hand;
  ir::Sensor sensor;
  sim::SkinLayout skin;
};

// nullptr when the kinematics file is absent (callers skip); a failed load is a test failure.
inline const HandFixtureData* LoadHand() {
  static std::unique_ptr<HandFixtureData> data = []() -> std::unique_ptr<HandFixtureData> {
    if (!Exists(KinematicsPath())) return nullptr;
    auto hand = sim::HandKinematics::Load(KinematicsPath());
    if (!hand.ok()) {
      ADD_FAILURE() << hand.status().message();
      return nullptr;
    }
    auto sensor = sim::LoadSensorFile(SensorPath());
    if (!sensor.ok()) {
      ADD_FAILURE() << sensor.status().message();
      return nullptr;
    }
    auto skin = sim::SkinLayout::Build(*sensor, *hand);
    if (!skin.ok()) {
      ADD_FAILURE() << skin.status().message();
      return nullptr;
    }
    return std::make_unique<HandFixtureData>(HandFixtureData{*hand, *sensor, *skin});
  }();
  return data.get();
}

}  // namespace taxel::testing

// Skips unless the Allegro hand's kinematics are in the shared folder; binds `hand_data`.
#define TAXEL_REQUIRE_HAND(hand_data)                                                              \
  const ::taxel::testing::HandFixtureData* hand_data = ::taxel::testing::LoadHand();               \
  if (hand_data == nullptr) {                                                                     \
    if (::testing::Test::HasFailure()) return;                                                    \
    GTEST_SKIP() << "Allegro hand kinematics not found at " << ::taxel::testing::KinematicsPath() \
                 << " (set TAXEL_SHARED_DIR to the folder holding sensors/)";                     \
  }
