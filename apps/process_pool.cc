#include "apps/process_pool.h"

#include <fcntl.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <thread>

#include "core/errors.h"
#include "core/format.h"
#include "core/paths.h"

namespace difftop {

ProcessPool::~ProcessPool() { StopAll(); }

pid_t ProcessPool::Start(const std::string& executable, const std::vector<std::string>& args,
                         const std::string& log_path) {
  std::vector<std::string> all = {executable};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t parent = ::getpid();
  std::fflush(stdout);
  std::fflush(stderr);
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error(std::string("fork failed: ") + std::strerror(errno));
  if (pid == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(127);
    const int log = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int null = ::open("/dev/null", O_RDONLY);
    if (log >= 0) {
      ::dup2(log, STDOUT_FILENO);
      ::dup2(log, STDERR_FILENO);
    }
    if (null >= 0) ::dup2(null, STDIN_FILENO);
    ::execv(argv[0], argv.data());
    const char msg[] = "bench: exec of the difftop executable failed\n";
    [[maybe_unused]] const ssize_t w = ::write(STDERR_FILENO, msg, sizeof(msg) - 1);
    ::_exit(127);
  }
  children_.push_back({pid, std::chrono::steady_clock::now()});
  return pid;
}

ProcessPool::Exit ProcessPool::WaitAny() {
  DIFFTOP_CHECK_MSG(!children_.empty(), "ProcessPool::WaitAny: no child is running");
  while (true) {
    for (std::size_t k = 0; k < children_.size(); ++k) {
      int status = 0;
      if (::waitpid(children_[k].pid, &status, WNOHANG) != children_[k].pid) continue;
      const Child child = children_[k];
      children_.erase(children_.begin() + static_cast<std::ptrdiff_t>(k));
      const double seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - child.start).count();
      return {child.pid, status, seconds};
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

void ProcessPool::StopAll() {
  for (const Child& c : children_) ::kill(c.pid, SIGTERM);
  for (const Child& c : children_) {
    int status = 0;
    ::waitpid(c.pid, &status, 0);
  }
  children_.clear();
}

std::string DescribeExit(int status) {
  if (WIFEXITED(status)) return "worker exited with status " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    const char* name = ::strsignal(sig);
    return "worker killed by signal " + std::to_string(sig) + " (" + (name ? name : "?") + ")";
  }
  return "worker ended with wait status " + std::to_string(status);
}

bool ExitedWithZero(int status) { return WIFEXITED(status) && WEXITSTATUS(status) == 0; }

bool IsInterruption(int status) {
  if (!WIFSIGNALED(status)) return false;
  const int sig = WTERMSIG(status);
  return sig == SIGINT || sig == SIGTERM || sig == SIGHUP;
}

std::string LogTail(const std::string& path, int lines) {
  std::string text;
  try {
    text = ReadFile(path);
  } catch (const DataError&) {
    return "";
  }
  std::vector<std::string> kept;
  std::size_t end = text.size();
  while (end > 0 && static_cast<int>(kept.size()) < lines) {
    const std::size_t start = text.rfind('\n', end - 1);
    const std::size_t from = start == std::string::npos ? 0 : start + 1;
    std::string line = text.substr(from, end - from);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (const std::size_t cr = line.rfind('\r'); cr != std::string::npos) line = line.substr(cr + 1);
    if (!line.empty()) kept.insert(kept.begin(), line);
    if (start == std::string::npos) break;
    end = start;
  }
  return Join(kept, "\n");
}

}  // namespace difftop
