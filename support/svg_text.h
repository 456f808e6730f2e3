// What the SVG writers (training curves, confusion matrices, sweep plots) share: numbers in
// short form and text escaped for an attribute or element.
#pragma once

#include <cstdio>
#include <string>

namespace taxel::svg {

inline std::string Number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

inline std::string Escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c == '<') out += "&lt;";
    else if (c == '>') out += "&gt;";
    else if (c == '&') out += "&amp;";
    else if (c == '\'') out += "&apos;";
    else out += c;
  }
  return out;
}

}  // namespace taxel::svg
