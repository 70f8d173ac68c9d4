// Frames rendered on a pool of threads and handed, in order, to one consumer (the video writer) on
// the calling thread, through a small ring of frame buffers: rendering and encoding overlap, and
// memory stays a few frames whatever the clip's length.
#pragma once

#include <cstdint>
#include <functional>

namespace llanim::render {

struct PipelineTimes {
  double render = 0;        // seconds spent rendering, summed over the threads
  double render_cpu = 0;    // CPU seconds of the same (less than `render` when other processes take the cores)
  double consume = 0;       // seconds the consumer spent in `consume` (writing to ffmpeg)
  double wait = 0;          // seconds the consumer waited for a frame to be rendered
};

// render(frame, buffer, worker) fills `frame_bytes` bytes (worker in [0, threads), for its own
// scratch memory); consume(frame, buffer) receives frames 0, 1, ... in order. The first exception
// of either stops the others and is rethrown here.
PipelineTimes run_frame_pipeline(int64_t frames, int threads, size_t frame_bytes,
                                 const std::function<void(int64_t, uint8_t*, int)>& render,
                                 const std::function<void(int64_t, const uint8_t*)>& consume);

}  // namespace llanim::render
