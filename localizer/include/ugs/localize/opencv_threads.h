// OpenCV's parallel loops (remap, resize, SIFT's pyramid and descriptors)
// run in an arena of OpenCV's own, whatever TBB arena calls them: they
// escape the thread limit of LocalizeOptions::num_threads (`ugs-loc
// --threads`). RouteOpenCvThreadsToCallerArena makes OpenCV run each
// parallel loop in the calling thread's current TBB arena instead, so the
// Localizer's arena bounds them too.
//
// It is process-wide (cv::parallel::setParallelForBackend), so the library
// never calls it on its own: a program that owns its process calls it once
// at start (ugs-loc does); an application embedding the Localizer decides.
// Afterwards cv::setNumThreads has no effect: OpenCV's loops outside any
// arena use TBB's default one (all hardware threads).
#pragma once

namespace ugs {

// Idempotent and thread-safe.
void RouteOpenCvThreadsToCallerArena();

}  // namespace ugs
