// Plan files: a versioned little-endian binary format, written atomically by the compiler and
// read by the executor with every length checked against the file before it is used.
#pragma once

#include <string>
#include <string_view>

#include "plan/plan.h"
#include "support/status.h"

namespace taxel::plan {

// The 8 bytes every plan file starts with.
inline constexpr std::string_view kPlanMagic = "TAXELPLN";

std::string SerializePlan(const Plan& plan);
Expected<Plan> DeserializePlan(const std::string& bytes, const std::string& name_for_errors);

Status WritePlanFile(const Plan& plan, const std::string& path);  // temporary file + rename
Expected<Plan> ReadPlanFile(const std::string& path);

}  // namespace taxel::plan

namespace taxel::plan {
// Checks every size and index in a plan against its dimensions, so that a corrupted or
// hand-edited plan is refused before the executor indexes anything with it.
Status CheckPlan(const Plan& plan, const std::string& name_for_errors);
}  // namespace taxel::plan
