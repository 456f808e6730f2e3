// What the validation rules share: number formatting and the "place, field 'x': expected E,
// found F" messages. Internal to ir/ (not installed).
#pragma once

#include <cstdio>
#include <string>
#include <type_traits>
#include <utility>

#include "ir/model.h"
#include "support/status.h"

namespace taxel::ir::validation {

template <class T, std::enable_if_t<std::is_integral_v<T>, int> = 0>
inline std::string Str(T v) {
  return std::to_string(v);
}
inline std::string Str(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// Builds "field 'x': expected E, found F" errors for one place of the model.
class Where {
 public:
  explicit Where(std::string place) : place_(std::move(place)) {}
  Status Field(const std::string& field, const std::string& expected,
               const std::string& found) const {
    return Status::Error(place_ + ", field '" + field + "': expected " + expected + ", found " +
                         found);
  }
  Status Plain(const std::string& message) const { return Status::Error(place_ + ": " + message); }

 private:
  std::string place_;
};

// The sensor: taxel count and positions, patches, hypergraphs and every graph (the sensor's own
// when `graph_needed`, and each named one). Defined in validate_sensor.cc.
Status ValidateSensor(const Sensor& sensor, const Where& where, bool graph_needed);

}  // namespace taxel::ir::validation
