// Untrusted JSON (safetensors headers, dataset manifests, kinematics files): bounded nesting and
// no key twice, checked while parsing, and descriptions of values for error messages that never
// recurse into them (nlohmann's dump() does, so a deeply nested value would overflow the stack).
#pragma once

#include <nlohmann/json.hpp>

#include <string>
#include <string_view>

#include "support/status.h"

namespace taxel {

// Parses `text` as JSON, refusing nesting deeper than `max_depth` arrays/objects, NUL bytes
// and any key given twice in one object. Errors name the byte offset or the key.
Expected<nlohmann::json> ParseUntrustedJson(std::string_view text, int max_depth);

// A short description for messages: scalars as written (strings cut to 40 characters), arrays
// and objects by their size ("an array of 3 values").
std::string DescribeJsonValue(const nlohmann::json& value);

}  // namespace taxel
