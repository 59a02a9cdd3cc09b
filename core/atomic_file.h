#pragma once
/// Atomic replacement of output files, and the lock of an output directory.
///
/// Every file difftop writes (demonstration files, checkpoints and the files beside them, results,
/// tables) goes through AtomicFile: the bytes go to a unique temporary file in the same directory,
/// which is flushed to disk (fsync) and renamed over the target only when complete. So a reader sees
/// either the previous file or the new one, never a partial one, and a failed or killed writer leaves
/// the previous file untouched.
///
///   WriteFileAtomic("out/table.md", text);           // text files in one call
///
///   AtomicFile f("out/demos.h5");                    // writers that need a path (HDF5)
///   h5::File h = h5::File::Create(f.temp_path());
///   ... write, close h ...
///   f.Commit();                                      // fsync, rename, fsync the directory
///
/// Temporary files are named "<target>.<pid>.<8 random hex digits>.tmp" and created exclusively
/// (O_EXCL), so two processes writing the same target never share one. An AtomicFile destroyed without
/// Commit() removes its temporary file (every error path of a writer). A temporary file of a process
/// that no longer runs (one killed by SIGKILL, which runs no destructor) is removed by the next
/// AtomicFile for the same target.
///
/// Errors: DataError "<target>: ..." naming the target and what failed (missing or read-only
/// directory, disk full, rename).

#include <string>
#include <string_view>

namespace difftop {

class AtomicFile {
 public:
  /// Removes stale temporary files of `path` and creates a new one beside it (mode 0644).
  explicit AtomicFile(std::string path);
  /// Without Commit(), removes the temporary file; `path` is untouched.
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  /// The target.
  const std::string& path() const { return path_; }
  /// Where to write. Another library may reopen it by name (HDF5 truncates and rewrites it).
  const std::string& temp_path() const { return temp_; }

  /// Appends bytes to the temporary file.
  void Write(std::string_view bytes);
  /// Flushes the temporary file to disk, renames it over the target and flushes the directory. Throws
  /// (after removing the temporary file) when any step fails. Further calls are errors.
  void Commit();
  /// Removes the temporary file now (what the destructor does without Commit).
  void Abandon();

 private:
  std::string path_, temp_;
  int fd_ = -1;
  bool done_ = false;
};

/// Writes `contents` to `path` through an AtomicFile.
void WriteFileAtomic(const std::string& path, const std::string& contents);

/// Whether `name` (a file name without directory) is a temporary file of the target file name `target`
/// ("<target>.<pid>.<hex>.tmp"); *pid receives its writer's process id.
bool IsTempFileOf(const std::string& name, const std::string& target, long* pid);

/// Removes the temporary files of `path` whose writer process no longer exists. Returns how many.
int RemoveStaleTempFiles(const std::string& path);

/// Throws ConfigError located at `flag` ("--out") unless a file can be created in `dir` (which must
/// exist and be a writable directory): the check a command makes before its work starts.
void CheckWritableDirectory(const std::string& dir, const std::string& flag);

/// An exclusive lock on a directory: flock on <dir>/.lock, which holds the holder's pid, host, command
/// and start time. The lock is released when the DirectoryLock is destroyed or its process ends (also
/// by SIGKILL: the kernel releases it); the file stays.
class DirectoryLock {
 public:
  /// Creates `dir` if needed and takes the lock without waiting. ConfigError located at `dir` naming
  /// the holder (its pid, host, command and start time) when another process holds it.
  DirectoryLock(const std::string& dir, const std::string& command);
  ~DirectoryLock();
  DirectoryLock(const DirectoryLock&) = delete;
  DirectoryLock& operator=(const DirectoryLock&) = delete;

  /// "<dir>/.lock"
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
};

}  // namespace difftop
