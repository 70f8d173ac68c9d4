// The MP4 writer: Debian's ffmpeg as a child process that reads raw rgb24 frames on its stdin
// and encodes them with libx264 (yuv420p) and the WAV, if any, as AAC, into an MP4 whose index
// sits at the front (-movflags +faststart) so that browsers start playing at once.
#pragma once

#include <sys/types.h>

#include <cstdint>
#include <filesystem>
#include <string>

namespace llanim::render {

namespace fs = std::filesystem;

struct VideoFormat {
  std::string ffmpeg = "ffmpeg";  // executable (a name looked up on PATH, or a path)
  int width = 640, height = 480;
  std::string fps = "30";         // ffmpeg's -framerate text
  fs::path wav;                   // optional soundtrack
  int crf = 23;
  std::string preset = "veryfast";
  int audio_kbps = 128;
};

class VideoWriter {
 public:
  // Starts ffmpeg writing `file`. `name` is the output the user asked for, named in errors.
  // Error when ffmpeg cannot be started (missing).
  VideoWriter(const VideoFormat& format, const fs::path& file, const fs::path& name);
  ~VideoWriter();  // kills a child that was not finished
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;

  // One frame of width x height x 3 bytes. Error with ffmpeg's last stderr line when it stopped.
  void write_frame(const uint8_t* rgb);
  // Ends the input and waits for ffmpeg; Error with its last stderr line when it failed.
  void finish();
  // CPU seconds ffmpeg used (user + system), known after finish().
  double cpu_seconds() const { return cpu_seconds_; }

 private:
  [[noreturn]] void fail_with_ffmpeg_message(int status);
  int wait_child();

  VideoFormat format_;
  fs::path name_;
  size_t frame_bytes_ = 0;
  pid_t pid_ = -1;
  int stdin_fd_ = -1;
  std::string stderr_path_;
  double cpu_seconds_ = 0;
};

}  // namespace llanim::render
