// Internal to the train command: progress as a bar redrawn in place on a
// terminal, or as plain lines (one per `every` seconds) when the log is a
// file or a pipe.
#pragma once

#include <chrono>
#include <iosfwd>
#include <string>
#include <utility>

#include "ugs/training/training_run.h"

namespace ugs::training_internal {

class ProgressPrinter {
 public:
  // elements: what TrainProgress::num_elements counts ("anchors", "gaussians").
  ProgressPrinter(std::ostream& out, bool bar, std::string elements, double plain_every_seconds = 10.0)
      : out_(out), bar_(bar), elements_(std::move(elements)), every_(plain_every_seconds) {}
  void Print(const TrainProgress& progress);
  void Finish();  // ends the bar's line

 private:
  std::ostream& out_;
  bool bar_;
  std::string elements_;
  double every_;
  double last_plain_ = -1e9;
  bool drawn_ = false;
};

}  // namespace ugs::training_internal
