// The training curves as a self-contained SVG: loss (train and test) and accuracy per epoch, in
// two panels, like the SGCN paper's Fig. 1 and 2.
#pragma once

#include <string>
#include <vector>

#include "train/trainer.h"

namespace taxel::runs {

std::string CurvesSvg(const std::vector<train::EpochMetrics>& history, const std::string& title);

}  // namespace taxel::runs
