#include "support/json_checks.h"

#include <set>
#include <vector>

namespace taxel {

namespace {

// One pass over the text outside strings, before the parser builds anything.
Status CheckNestingAndBytes(std::string_view text, int max_depth) {
  int depth = 0;
  bool in_string = false, escaped = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '\0') return Status::Error("JSON has a NUL byte at byte " + std::to_string(i));
    if (in_string) {
      if (escaped) escaped = false;
      else if (c == '\\') escaped = true;
      else if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > max_depth) {
        return Status::Error("JSON nested deeper than " + std::to_string(max_depth) + " levels at byte " +
                             std::to_string(i));
      }
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return Status::Ok();
}

}  // namespace

Expected<nlohmann::json> ParseUntrustedJson(std::string_view text, int max_depth) {
  TAXEL_RETURN_IF_ERROR(CheckNestingAndBytes(text, max_depth));
  std::vector<std::set<std::string>> keys_by_object;
  std::string duplicate;
  bool has_duplicate = false;
  const nlohmann::json::parser_callback_t watch = [&](int, nlohmann::json::parse_event_t event,
                                                      nlohmann::json& parsed) {
    using Event = nlohmann::json::parse_event_t;
    if (event == Event::object_start) {
      keys_by_object.emplace_back();
    } else if (event == Event::object_end) {
      if (!keys_by_object.empty()) keys_by_object.pop_back();
    } else if (event == Event::key && !keys_by_object.empty() && parsed.is_string() && !has_duplicate) {
      if (!keys_by_object.back().insert(parsed.get<std::string>()).second) {
        has_duplicate = true;
        duplicate = parsed.get<std::string>();
      }
    }
    return true;
  };
  nlohmann::json value = nlohmann::json::parse(text.begin(), text.end(), watch, /*allow_exceptions=*/false);
  if (value.is_discarded()) return Status::Error("not valid JSON");
  if (has_duplicate) return Status::Error("JSON has the key \"" + duplicate.substr(0, 80) + "\" twice in one object");
  return value;
}

std::string DescribeJsonValue(const nlohmann::json& value) {
  if (value.is_array()) return "an array of " + std::to_string(value.size()) + " values";
  if (value.is_object()) return "an object of " + std::to_string(value.size()) + " keys";
  if (value.is_string()) {
    const std::string& text = value.get_ref<const std::string&>();
    nlohmann::json shown = text.size() > 40 ? text.substr(0, 40) + "..." : text;
    return "the string " + shown.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  }
  return value.dump();  // null, a boolean or a number: no nesting
}

}  // namespace taxel
