#include <cstdio>

#include "cli/commands.h"

namespace taxel::cli {

int ReportError(const Status& status) {
  std::fprintf(stderr, "taxel: error: %s\n", status.message().c_str());
  return 1;
}

}  // namespace taxel::cli
