// ffmpeg as a subprocess (posix_spawnp): frames down a pipe, its stderr into a temporary file
// whose last line becomes the error message when it fails (docs/render.md "The video").
#include "core/render/video_writer.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "core/util/error.h"
#include "core/util/fs.h"

extern char** environ;

namespace llanim::render {

namespace {

// "file:" keeps a name with a colon or a leading '-' from reading as a protocol or an option.
std::string file_url(const fs::path& p) { return "file:" + p.string(); }

std::vector<std::string> ffmpeg_arguments(const VideoFormat& f, const fs::path& file) {
  std::vector<std::string> a = {f.ffmpeg, "-hide_banner", "-nostats", "-loglevel", "error", "-y",
                                "-f", "rawvideo", "-pix_fmt", "rgb24",
                                "-video_size", std::to_string(f.width) + "x" + std::to_string(f.height),
                                "-framerate", f.fps, "-i", "pipe:0"};
  if (!f.wav.empty()) a.insert(a.end(), {"-i", file_url(f.wav)});
  a.insert(a.end(), {"-map", "0:v:0"});
  if (!f.wav.empty()) a.insert(a.end(), {"-map", "1:a:0"});
  a.insert(a.end(), {"-c:v", "libx264", "-preset", f.preset, "-crf", std::to_string(f.crf), "-pix_fmt", "yuv420p"});
  if (!f.wav.empty()) a.insert(a.end(), {"-c:a", "aac", "-b:a", std::to_string(f.audio_kbps) + "k"});
  a.insert(a.end(), {"-movflags", "+faststart", "-f", "mp4", file_url(file)});
  return a;
}

// The last non-empty line of a file, trimmed and shortened to one readable line.
std::string last_line(const std::string& path) {
  std::string text;
  try {
    text = fs_util::read_file(path);
  } catch (const Error&) {
    return "";
  }
  size_t end = text.find_last_not_of(" \r\n\t");
  if (end == std::string::npos) return "";
  const size_t begin = text.find_last_of("\r\n", end);
  std::string line = text.substr(begin == std::string::npos ? 0 : begin + 1, end + 1 - (begin == std::string::npos ? 0 : begin + 1));
  if (line.size() > 300) line = line.substr(0, 300) + "...";
  return line;
}

}  // namespace

VideoWriter::VideoWriter(const VideoFormat& format, const fs::path& file, const fs::path& name)
    : format_(format), name_(name) {
  frame_bytes_ = static_cast<size_t>(format.width) * static_cast<size_t>(format.height) * 3;
  char tmpl[] = "/tmp/llanim-ffmpeg-XXXXXX";
  const int err_fd = ::mkstemp(tmpl);
  if (err_fd < 0) throw Error(std::string("cannot create a temporary file for ffmpeg's messages: ") + std::strerror(errno));
  stderr_path_ = tmpl;
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) {
    ::close(err_fd);
    throw Error(std::string("cannot create a pipe to ffmpeg: ") + std::strerror(errno));
  }
  // Frames are ~1 MB: a pipe that holds a whole one lets the renderer hand it over in one go.
  ::fcntl(fds[1], F_SETPIPE_SZ, 1 << 20);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, fds[0], 0);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_adddup2(&actions, err_fd, 2);
  const std::vector<std::string> args = ffmpeg_arguments(format, file);
  std::vector<char*> argv;
  for (const auto& s : args) argv.push_back(const_cast<char*>(s.c_str()));
  argv.push_back(nullptr);
  const int rc = ::posix_spawnp(&pid_, format.ffmpeg.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(fds[0]);
  ::close(err_fd);
  if (rc != 0) {
    ::close(fds[1]);
    ::unlink(stderr_path_.c_str());
    pid_ = -1;
    fail(format.ffmpeg, std::string("cannot run ffmpeg: ") + std::strerror(rc) +
                            " (install Debian's ffmpeg, or set render.ffmpeg to its path)");
  }
  stdin_fd_ = fds[1];
}

VideoWriter::~VideoWriter() {
  if (stdin_fd_ >= 0) ::close(stdin_fd_);
  if (pid_ > 0) {
    ::kill(pid_, SIGKILL);
    wait_child();
  }
  if (!stderr_path_.empty()) ::unlink(stderr_path_.c_str());
}

int VideoWriter::wait_child() {
  int status = 0;
  struct rusage usage {};
  while (::wait4(pid_, &status, 0, &usage) < 0 && errno == EINTR) {
  }
  cpu_seconds_ = static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
                 1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
  pid_ = -1;
  return status;
}

void VideoWriter::fail_with_ffmpeg_message(int status) {
  std::string why = last_line(stderr_path_);
  if (why.empty())
    why = WIFSIGNALED(status) ? "killed by signal " + std::to_string(WTERMSIG(status))
                              : "exit status " + std::to_string(WEXITSTATUS(status));
  fail(name_, "ffmpeg failed: " + why);
}

void VideoWriter::write_frame(const uint8_t* rgb) {
  size_t done = 0;
  while (done < frame_bytes_) {
    const ssize_t n = ::write(stdin_fd_, rgb + done, frame_bytes_ - done);
    if (n > 0) {
      done += static_cast<size_t>(n);
    } else if (n < 0 && errno == EINTR) {
      continue;
    } else {
      ::close(stdin_fd_);  // EPIPE: ffmpeg has exited
      stdin_fd_ = -1;
      fail_with_ffmpeg_message(wait_child());
    }
  }
}

void VideoWriter::finish() {
  ::close(stdin_fd_);
  stdin_fd_ = -1;
  const int status = wait_child();
  if (!(WIFEXITED(status) && WEXITSTATUS(status) == 0)) fail_with_ffmpeg_message(status);
}

}  // namespace llanim::render
