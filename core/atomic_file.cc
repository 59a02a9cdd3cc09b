#include "core/atomic_file.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <random>

#include "core/errors.h"
#include "core/paths.h"

namespace difftop {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void Fail(const std::string& path, const std::string& message) {
  throw DataError({path, 0, 0}, message);
}

std::string ErrnoText() { return std::strerror(errno); }

std::string RandomHex8() {
  static thread_local std::mt19937_64 rng(std::random_device{}() ^
                                          static_cast<uint64_t>(::getpid()) ^
                                          static_cast<uint64_t>(
                                              std::chrono::steady_clock::now().time_since_epoch().count()));
  static const char* digits = "0123456789abcdef";
  uint64_t bits = rng();
  std::string out(8, '0');
  for (char& c : out) {
    c = digits[bits & 15];
    bits >>= 4;
  }
  return out;
}

bool ProcessExists(long pid) {
  if (pid <= 0) return false;
  return ::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM;
}

// Flushes the directory entry of a rename to disk (best effort: some filesystems refuse fsync on a
// directory).
void SyncDirectory(const std::string& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

}  // namespace

bool IsTempFileOf(const std::string& name, const std::string& target, long* pid) {
  const std::string prefix = target + ".";
  const std::string suffix = ".tmp";
  if (name.size() < prefix.size() + suffix.size() + 3 || !name.starts_with(prefix) || !name.ends_with(suffix)) {
    return false;
  }
  const std::string middle = name.substr(prefix.size(), name.size() - prefix.size() - suffix.size());
  const std::size_t dot = middle.find('.');
  if (dot == std::string::npos || dot == 0 || middle.size() - dot - 1 != 8) return false;
  const std::string pid_text = middle.substr(0, dot), hex = middle.substr(dot + 1);
  if (pid_text.find_first_not_of("0123456789") != std::string::npos) return false;
  if (hex.find_first_not_of("0123456789abcdef") != std::string::npos) return false;
  if (pid != nullptr) *pid = std::stol(pid_text);
  return true;
}

int RemoveStaleTempFiles(const std::string& path) {
  const fs::path p(path);
  const std::string target = p.filename().string();
  std::error_code ec;
  fs::directory_iterator it(p.has_parent_path() ? p.parent_path() : fs::path("."), ec);
  if (ec) return 0;
  int removed = 0;
  for (const fs::directory_entry& e : it) {
    long pid = 0;
    if (!IsTempFileOf(e.path().filename().string(), target, &pid) || ProcessExists(pid)) continue;
    std::error_code rm;
    if (fs::remove(e.path(), rm)) ++removed;
  }
  return removed;
}

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)) {
  const std::string dir = DirName(path_);
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) Fail(path_, "cannot write the file: directory '" + dir + "' does not exist");
  if (fs::is_directory(path_, ec)) Fail(path_, "is a directory: cannot write a file there");
  RemoveStaleTempFiles(path_);
  for (int attempt = 0; attempt < 100 && fd_ < 0; ++attempt) {
    temp_ = path_ + "." + std::to_string(::getpid()) + "." + RandomHex8() + ".tmp";
    fd_ = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd_ < 0 && errno != EEXIST) {
      Fail(path_, "cannot create a temporary file beside it (" + ErrnoText() + "): is the directory writable?");
    }
  }
  if (fd_ < 0) Fail(path_, "cannot create a unique temporary file beside it");
}

AtomicFile::~AtomicFile() { Abandon(); }

void AtomicFile::Abandon() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  if (!done_) {
    ::unlink(temp_.c_str());
    done_ = true;
  }
}

void AtomicFile::Write(std::string_view bytes) {
  if (done_) throw std::logic_error("AtomicFile::Write after Commit or Abandon (" + path_ + ")");
  while (!bytes.empty()) {
    const ssize_t n = ::write(fd_, bytes.data(), bytes.size());
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = ErrnoText();
      Abandon();
      Fail(path_, "write failed (" + why + "): is the disk full? The previous file is untouched");
    }
    bytes.remove_prefix(static_cast<std::size_t>(n));
  }
}

void AtomicFile::Commit() {
  if (done_) throw std::logic_error("AtomicFile::Commit after Commit or Abandon (" + path_ + ")");
  if (::fsync(fd_) != 0) {
    const std::string why = ErrnoText();
    Abandon();
    Fail(path_, "cannot flush the file to disk (" + why + "): is the disk full? The previous file is untouched");
  }
  ::close(fd_);
  fd_ = -1;
  if (::rename(temp_.c_str(), path_.c_str()) != 0) {
    const std::string why = ErrnoText();
    Abandon();
    Fail(path_, "cannot move the finished file into place (" + why + ")");
  }
  done_ = true;
  SyncDirectory(DirName(path_));
}

void WriteFileAtomic(const std::string& path, const std::string& contents) {
  AtomicFile f(path);
  f.Write(contents);
  f.Commit();
}

void CheckWritableDirectory(const std::string& dir, const std::string& flag) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) {
    throw ConfigError({flag}, "directory '" + dir + "' does not exist (create it first, or choose another path)");
  }
  if (!fs::is_directory(dir, ec)) throw ConfigError({flag}, "'" + dir + "' is not a directory");
  if (::access(dir.c_str(), W_OK | X_OK) != 0) {
    throw ConfigError({flag}, "directory '" + dir + "' is not writable (" + ErrnoText() + ")");
  }
}

// ---------------------------------------------------------------------------------------------------
// DirectoryLock

namespace {

std::string HostName() {
  char buf[256] = {};
  if (::gethostname(buf, sizeof(buf) - 1) != 0) return "?";
  return buf;
}

std::string NowText() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  ::gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string ReadHolder(int fd) {
  std::string text;
  char buf[512];
  ssize_t n = 0;
  off_t at = 0;
  while ((n = ::pread(fd, buf, sizeof(buf), at)) > 0 && text.size() < 4096) {
    text.append(buf, static_cast<std::size_t>(n));
    at += n;
  }
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
  for (char& c : text) {
    if (c == '\n') c = ',';
  }
  return text.empty() ? "a process that has not yet written its name" : text;
}

}  // namespace

DirectoryLock::DirectoryLock(const std::string& dir, const std::string& command) : path_(dir + "/.lock") {
  MakeDirs(dir);
  fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw ConfigError({dir}, "cannot create the lock file " + path_ + ": " + ErrnoText());
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    const std::string holder = ReadHolder(fd_);
    ::close(fd_);
    fd_ = -1;
    if (err == EWOULDBLOCK) {
      throw ConfigError({dir}, "another run is writing this directory (" + holder +
                                   "; lock " + path_ + "): wait for it to finish, or choose another --out");
    }
    throw ConfigError({dir}, "cannot lock " + path_ + ": " + std::strerror(err));
  }
  const std::string text = "pid " + std::to_string(::getpid()) + "\nhost " + HostName() + "\ncommand " +
                           command + "\nstarted " + NowText() + "\n";
  if (::ftruncate(fd_, 0) != 0 || ::pwrite(fd_, text.data(), text.size(), 0) != static_cast<ssize_t>(text.size())) {
    // The lock holds without the note; a second run then names no holder, which is all that is lost.
  }
}

DirectoryLock::~DirectoryLock() {
  if (fd_ < 0) return;
  [[maybe_unused]] const int r = ::ftruncate(fd_, 0);
  ::flock(fd_, LOCK_UN);
  ::close(fd_);
}

}  // namespace difftop
