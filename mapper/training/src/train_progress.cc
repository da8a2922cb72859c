#include "train_progress.h"

#include <cmath>
#include <cstdio>
#include <ostream>
#include <string>

namespace ugs::training_internal {
namespace {

std::string Duration(double seconds) {
  const long s = std::lround(std::max(0.0, seconds));
  char text[32];
  if (s >= 3600) std::snprintf(text, sizeof text, "%ldh%02ldm", s / 3600, (s / 60) % 60);
  else std::snprintf(text, sizeof text, "%ldm%02lds", s / 60, s % 60);
  return text;
}

std::string Figures(const TrainProgress& p, const std::string& elements) {
  char text[256];
  std::snprintf(text, sizeof text, "it %d/%d  loss %.4f  psnr %.2f  %s %zu  rendered %zu  %.2f it/s  ETA %s",
                p.iteration, p.iterations, p.loss, p.psnr, elements.c_str(), p.num_elements, p.num_kept, p.iterations_per_second,
                Duration(p.eta_seconds).c_str());
  return text;
}

}  // namespace

void ProgressPrinter::Print(const TrainProgress& p) {
  if (bar_) {
    constexpr int kWidth = 24;
    const int filled = static_cast<int>(std::lround(p.progress * kWidth));
    out_ << "\r[" << std::string(filled, '#') << std::string(kWidth - filled, '.') << "] " << Figures(p, elements_) << "   "
         << std::flush;
    drawn_ = true;
    return;
  }
  if (p.seconds - last_plain_ < every_ && p.progress < 1.0) return;
  last_plain_ = p.seconds;
  out_ << "train: " << Figures(p, elements_) << "\n" << std::flush;
}

void ProgressPrinter::Finish() {
  if (bar_ && drawn_) out_ << "\n" << std::flush;
  drawn_ = false;
}

}  // namespace ugs::training_internal
