// Runs the built `taxel` binary with arguments and collects its exit code and output.
#pragma once

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace taxel::testing {

struct Outcome {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

// `prefix` goes before the binary in the shell command (e.g. "ulimit -v N; exec timeout 10 ").
inline Outcome Taxel(const std::string& args, const std::string& prefix = "") {
  const std::string cmd = prefix + std::string(TAXEL_BINARY_DIR) + "/cli/taxel " + args + " 2>&1";
  Outcome out;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) out.output.append(buf.data(), n);
  const int status = pclose(pipe);
  out.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return out;
}

}  // namespace taxel::testing
