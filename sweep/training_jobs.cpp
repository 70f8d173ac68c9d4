// Training a sweep's runs in this process or in child processes (see training_jobs.h).
#include "sweep/training_jobs.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
#include <map>
#include <sstream>

#include <spdlog/spdlog.h>

#include "core/util/error.h"
#include "core/util/fs.h"
#include "train/checkpoint.h"
#include "train/trainer.h"
#include "train/training_run.h"

extern char** environ;

namespace llanim::sweep {

const char* training_name(Training t) {
  switch (t) {
    case Training::AlreadyTrained: return "already trained";
    case Training::Trained: return "trained";
    case Training::Resumed: return "resumed";
  }
  return "?";
}

bool run_finished(const fs::path& run) {
  if (!fs::exists(run / "checkpoints" / "last")) return false;
  const auto st = train::read_training_state(train::resolve_checkpoint(run, "last"));
  return train::TrainOptions::from_config(train::load_run_config(run)).finished(st.epoch, st.global_step);
}

namespace {

// One run to train in a child process.
struct ChildJob {
  const SweepRun* run = nullptr;
  bool resume = false;
  fs::path config_file;  // the run's config for a fresh start, removed once the child is done
  fs::path log;          // <out>/<run>.train-output.log
  pid_t pid = -1;
};

fs::path own_executable() {
  char exe[4096];
  const ssize_t n = ::readlink("/proc/self/exe", exe, sizeof exe - 1);
  if (n <= 0) throw Error("sweep: cannot find this executable (/proc/self/exe) to start the training jobs");
  exe[n] = '\0';
  return exe;
}

// Starts `exe --threads T train (--config F | --resume R) --quiet` with stdout and stderr in the log.
pid_t start_child(const fs::path& exe, int64_t threads, const ChildJob& job) {
  std::vector<std::string> args = {exe.string(), "--threads", std::to_string(threads), "train"};
  if (job.resume) args.insert(args.end(), {"--resume", job.run->dir.string()});
  else args.insert(args.end(), {"--config", job.config_file.string()});
  args.push_back("--quiet");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, job.log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  posix_spawn_file_actions_addclose(&actions, STDIN_FILENO);
  pid_t pid = -1;
  const int err = ::posix_spawn(&pid, exe.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (err != 0) fail(exe, "cannot start the training of " + job.run->name + ": " + std::strerror(err));
  return pid;
}

// The last non-empty line of a child's log: usually the error it stopped with.
std::string last_line(const fs::path& log) {
  std::string text;
  try {
    text = fs_util::read_file(log);
  } catch (const std::exception&) {
    return "";
  }
  std::istringstream in(text);
  std::string line, last;
  while (std::getline(in, line))
    if (line.find_first_not_of(" \t\r") != std::string::npos) last = line;
  return last;
}

std::string exit_text(int status) {
  if (WIFEXITED(status)) return "exit status " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) return std::string("killed by signal ") + std::to_string(WTERMSIG(status));
  return "status " + std::to_string(status);
}

// Keeps `jobs` children running until every job has ended; returns one line per failure.
std::vector<std::string> run_children(std::vector<ChildJob>& todo, const TrainingOptions& opt) {
  const fs::path exe = opt.executable.empty() ? own_executable() : opt.executable;
  std::map<pid_t, ChildJob*> running;
  std::vector<std::string> failures;
  size_t next = 0;
  while (next < todo.size() || !running.empty()) {
    while (next < todo.size() && static_cast<int64_t>(running.size()) < opt.jobs) {
      ChildJob& j = todo[next++];
      spdlog::info("sweep: {} {} in a child process ({} thread{}), output in {}", j.resume ? "resuming" : "training",
                   j.run->name, opt.threads_per_job, opt.threads_per_job == 1 ? "" : "s", j.log.string());
      j.pid = start_child(exe, opt.threads_per_job, j);
      running[j.pid] = &j;
    }
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, 0);
    if (pid < 0) {
      if (errno == EINTR) continue;
      throw Error(std::string("sweep: waiting for the training jobs: ") + std::strerror(errno));
    }
    const auto it = running.find(pid);
    if (it == running.end()) continue;  // not one of ours
    ChildJob& j = *it->second;
    running.erase(it);
    if (!j.config_file.empty()) fs::remove(j.config_file);
    if (status != 0) {
      const std::string why = last_line(j.log);
      failures.push_back(j.run->name + ": training failed (" + exit_text(status) + ")" + (why.empty() ? "" : ": " + why) +
                         "; see " + j.log.string());
    } else if (opt.progress) {
      spdlog::info("sweep: {} trained", j.run->name);
    }
  }
  return failures;
}

}  // namespace

std::vector<Training> train_runs(const SweepPlan& plan, const TrainingOptions& opt) {
  std::vector<Training> done(plan.runs.size(), Training::AlreadyTrained);
  std::vector<ChildJob> children;
  for (size_t i = 0; i < plan.runs.size(); ++i) {
    const SweepRun& run = plan.runs[i];
    if (run_finished(run.dir)) {
      spdlog::info("sweep: {} already trained", run.name);
      continue;
    }
    const bool resume = fs::exists(run.dir / "checkpoints" / "last");
    done[i] = resume ? Training::Resumed : Training::Trained;
    if (opt.jobs == 1) {
      train::TrainRequest req;
      req.run_dir = run.dir;
      req.progress = opt.progress;
      req.resume = resume;
      spdlog::info("sweep: {} {}", resume ? "resuming" : "training", run.name);
      train::train(resume ? train::load_run_config(run.dir) : plan.run_config(run), req);
      continue;
    }
    ChildJob j;
    j.run = &run;
    j.resume = resume;
    j.log = plan.out / (run.name + ".train-output.log");
    if (!resume) {
      j.config_file = plan.out / (run.name + ".config.yaml");
      plan.run_config(run).save(j.config_file);
    }
    children.push_back(std::move(j));
  }
  if (children.empty()) return done;
  const auto failures = run_children(children, opt);
  if (!failures.empty()) {
    std::string msg = "sweep: " + std::to_string(failures.size()) + " of " + std::to_string(children.size()) +
                      " training job" + (children.size() == 1 ? "" : "s") + " failed (the others trained; a rerun "
                      "resumes the failed ones):";
    for (const auto& f : failures) msg += "\n  " + f;
    throw Error(msg);
  }
  return done;
}

}  // namespace llanim::sweep
