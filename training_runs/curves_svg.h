// The training curves as a self-contained SVG: loss and accuracy (train, test and, with a
// validation part, validation) per epoch in two panels, like the SGCN paper's Fig. 1 and 2, with
// axis ticks at round values and the validation-chosen epoch marked.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "train/trainer.h"

namespace taxel::runs {

struct CurvesLabels {
  std::string loss = "MSE on spike rates";  // the loss as trained
  std::string accuracy = "accuracy";        // static runs: "exact match"
  uint32_t chosen_epoch = 0;                // marked with a dashed line; 0: none
};

std::string CurvesSvg(const std::vector<train::EpochMetrics>& history, const std::string& title,
                      const CurvesLabels& labels = {});

// Axis ticks at round values (1, 2 or 5 x 10^k apart) from 0 to at least `top`, about `count`
// of them; the last is the axis end.
std::vector<double> RoundTicks(double top, int count);

}  // namespace taxel::runs
