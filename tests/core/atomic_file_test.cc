// Atomic outputs (core/atomic_file.h), the directory lock, dataset checksums (core/h5.h) on demo files and
// checkpoints, and HDF5 on a full filesystem: a failed write leaves the previous file byte-identical and
// no temporary file, and the process exits normally (no crash in HDF5's shutdown).
#include "core/atomic_file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <sys/statvfs.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "core/checkpoint.h"
#include "core/demo_file.h"
#include "core/digest.h"
#include "core/errors.h"
#include "core/h5.h"
#include "core/paths.h"
#include "tests/core/scratch_dir_testing.h"

namespace difftop {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::StartsWith;

using AtomicFileTest = testing::ScratchDirTest;

std::string Bytes(const std::string& path) { return ReadFile(path); }

void Overwrite(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
}

// Flips one bit of the only occurrence of `pattern` in the file (so the test damages exactly the data
// it means to).
void FlipByteOf(const std::string& path, const std::string& pattern) {
  std::string bytes = Bytes(path);
  const std::size_t at = bytes.find(pattern);
  ASSERT_NE(at, std::string::npos) << "pattern not found in " << path;
  ASSERT_EQ(bytes.find(pattern, at + 1), std::string::npos) << "pattern not unique in " << path;
  bytes[at + 1] ^= 0x10;
  Overwrite(path, bytes);
}

// Clears the whole-file digest line that difftop's HDF5 writers put in front of a file (h5::File::
// CloseToImage), leaving a file like one from another writer: only the per-dataset digests remain.
void BlankFileDigest(const std::string& path) {
  std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
  const std::string blank(64, '\0');
  ASSERT_TRUE(f.write(blank.data(), static_cast<std::streamsize>(blank.size())));
}

TEST_F(AtomicFileTest, ReplacesTheFileAndLeavesNoTemporary) {
  const std::string path = Path("a.txt");
  WriteFileAtomic(path, "one\n");
  WriteFileAtomic(path, "two\n");
  EXPECT_EQ(Bytes(path), "two\n");
  EXPECT_EQ(Files(), std::vector<std::string>{"a.txt"});
}

TEST_F(AtomicFileTest, WithoutCommitTheOldFileStaysAndTheTemporaryGoes) {
  const std::string path = Path("a.txt");
  WriteFileAtomic(path, "old\n");
  {
    AtomicFile f(path);
    EXPECT_THAT(fs::path(f.temp_path()).filename().string(), StartsWith("a.txt." + std::to_string(::getpid()) + "."));
    long pid = 0;
    EXPECT_TRUE(IsTempFileOf(fs::path(f.temp_path()).filename().string(), "a.txt", &pid));
    EXPECT_EQ(pid, ::getpid());
    f.Write("half of the new");
    EXPECT_EQ(Files().size(), 2u);
  }
  EXPECT_EQ(Bytes(path), "old\n");
  EXPECT_EQ(Files(), std::vector<std::string>{"a.txt"});
}

TEST_F(AtomicFileTest, TwoWritersOfOneTargetGetTheirOwnTemporaries) {
  const std::string path = Path("a.txt");
  AtomicFile first(path), second(path);
  EXPECT_NE(first.temp_path(), second.temp_path());
  first.Write("first\n");
  second.Write("second\n");
  second.Commit();
  first.Commit();
  EXPECT_EQ(Bytes(path), "first\n");  // one complete file, never a mix
  EXPECT_EQ(Files(), std::vector<std::string>{"a.txt"});
}

TEST_F(AtomicFileTest, StaleTemporariesOfDeadProcessesAreRemoved) {
  // A pid that is not running: a child that has exited and been reaped.
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  int status = 0;
  ::waitpid(child, &status, 0);
  const std::string dead = Path("a.txt." + std::to_string(child) + ".0123abcd.tmp");
  const std::string alive = Path("a.txt." + std::to_string(::getpid()) + ".89abcdef.tmp");
  const std::string other = Path("b.txt." + std::to_string(child) + ".0123abcd.tmp");
  for (const std::string& p : {dead, alive, other}) Overwrite(p, "partial");
  WriteFileAtomic(Path("a.txt"), "done\n");
  EXPECT_FALSE(FileExists(dead));
  EXPECT_TRUE(FileExists(alive));  // its writer (this process) may still be writing it
  EXPECT_TRUE(FileExists(other));  // another target's
  EXPECT_FALSE(IsTempFileOf("a.txt.12.zz.tmp", "a.txt", nullptr));
  EXPECT_FALSE(IsTempFileOf("a.txt", "a.txt", nullptr));
}

TEST_F(AtomicFileTest, MissingOrReadOnlyDirectoriesAreLocatedErrors) {
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { WriteFileAtomic(Path("no/such/a.txt"), "x"); }),
              HasSubstr("directory '" + Path("no/such") + "' does not exist"));
  EXPECT_THAT(testing::ErrorOf<ConfigError>([&] { CheckWritableDirectory(Path("missing"), "--out"); }),
              StartsWith("--out: directory '" + Path("missing") + "' does not exist"));
  Overwrite(Path("file"), "x");
  EXPECT_THAT(testing::ErrorOf<ConfigError>([&] { CheckWritableDirectory(Path("file"), "--out"); }),
              HasSubstr("is not a directory"));
}

TEST_F(AtomicFileTest, ADirectoryLockNamesItsHolder) {
  const std::string dir = Path("out");
  {
    const DirectoryLock lock(dir, "difftop bench --suite tiny");
    EXPECT_THAT(Bytes(lock.path()), HasSubstr("pid " + std::to_string(::getpid())));
    const std::string error =
        testing::ErrorOf<ConfigError>([&] { DirectoryLock second(dir, "difftop bench --suite other"); });
    EXPECT_THAT(error, StartsWith(dir + ": another run is writing this directory (pid " +
                                  std::to_string(::getpid())));
    EXPECT_THAT(error, HasSubstr("command difftop bench --suite tiny"));
    EXPECT_THAT(error, HasSubstr("started 20"));
  }
  const DirectoryLock again(dir, "difftop bench");  // released with its holder
  // A lock held by another process (the kernel releases it when that process dies, SIGKILL included).
  const pid_t child = ::fork();
  if (child == 0) {
    try {
      DirectoryLock other(dir, "child");
    } catch (const ConfigError&) {
      ::_exit(7);
    }
    ::_exit(0);
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 7);
}

// ---- Checksums

using ChecksumTest = testing::ScratchDirTest;

TEST_F(ChecksumTest, EveryDatasetCarriesItsDigestAndAFlippedByteIsNamed) {
  const std::string path = Path("a.h5");
  const std::vector<int32_t> values = {0x5a5a1234, 2, 3, 4, 5, 6};
  {
    const h5::File f = h5::File::Create(path);
    f.Write<int32_t>("data/values", values, {2, 3});
    f.WriteString("data/text", "hello checksum");
  }
  EXPECT_EQ(h5::File::Open(path).Read<int32_t>("data/values").data, values);
  FlipByteOf(path, std::string("\x34\x12\x5a\x5a", 4));
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { h5::File::Open(path).Read<int32_t>("data/values"); }),
              StartsWith(path + ": /data/values: checksum mismatch (attribute fnv1a64 is " +
                         Hex64(Fnv1a64(values.data(), values.size() * 4)) + ", the data gives "));
  EXPECT_EQ(h5::File::Open(path).ReadString("data/text"), "hello checksum");
  FlipByteOf(path, "hello checksum");
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { h5::File::Open(path).ReadString("data/text"); }),
              HasSubstr("/data/text: checksum mismatch"));
}

DemoEpisode MarkedEpisode(float marker) {
  DemoEpisode e;
  e.seed = 3;
  e.success = true;
  e.mode = "scripted";
  e.action_dim = 2;
  e.state_dim = 1;
  for (int t = 0; t < 4; ++t) {
    e.actions.insert(e.actions.end(), {t == 2 ? marker : 0.25f * t, -0.5f});
    e.states.push_back(0.1 * t);
    e.rewards.push_back(0.0f);
    e.dones.push_back(t == 3);
    const float pos[6] = {1, 2, 3, 4, 5, static_cast<float>(t)};
    e.AppendObs("agent_pos", {6}, pos);
  }
  return e;
}

TEST_F(ChecksumTest, AFlippedByteInADemoDatasetIsDetectedOnLoad) {
  const std::string path = Path("demos.h5");
  {
    DemoWriter w(path, "toy", "name: toy\n");
    w.SetCacheKey("0123456789abcdef");
    w.Write(MarkedEpisode(0.8765432f));
    w.Finish(1, 0);
  }
  EXPECT_EQ(VerifyDemoFile(path).cache_key, "0123456789abcdef");
  const float marker = 0.8765432f;
  FlipByteOf(path, std::string(reinterpret_cast<const char*>(&marker), 4));
  // The whole-file digest refuses the file before HDF5 reads it...
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { ReadDemoEpisode(path, 0); }),
              StartsWith(path + ": /: the file's digest does not match its bytes"));
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { VerifyDemoFile(path); }), HasSubstr("digest does not match"));
  // ...and without that line (a file from another writer) the dataset's own digest names the dataset.
  BlankFileDigest(path);
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { ReadDemoEpisode(path, 0); }),
              StartsWith(path + ": /data/demo_0/actions: checksum mismatch"));
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { VerifyDemoFile(path); }), HasSubstr("/data/demo_0/actions"));
}

TEST_F(ChecksumTest, AFlippedByteInCheckpointWeightsIsDetectedOnLoad) {
  Rng rng(1);
  nn::Sequential<float> net = nn::MakeMlp<float>({3, 4, 2}, nn::Activation::kReLU, true, nn::Activation::kIdentity, &rng);
  nn::Vector<float> theta = net.parameters();
  const float marker = 12345.678f;
  theta[0] = marker;
  net.set_parameters(theta);
  const std::string path = Path("ckpt.h5");
  {
    CheckpointWriter w(path);
    w.WriteNetwork("actor", net);
    w.Commit();
  }
  nn::Sequential<float> read = net;
  CheckpointReader(path).ReadNetwork("actor", &read);
  FlipByteOf(path, std::string(reinterpret_cast<const char*>(&marker), 4));
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { CheckpointReader{path}; }),
              StartsWith(path + ": /: the file's digest does not match its bytes"));
  BlankFileDigest(path);
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { CheckpointReader(path).ReadNetwork("actor", &read); }),
              StartsWith(path + ": /networks/actor/"));
  EXPECT_THAT(testing::ErrorOf<DataError>([&] { CheckpointReader(path).ReadNetwork("actor", &read); }),
              HasSubstr("checksum mismatch"));
}

TEST_F(ChecksumTest, AnExistingDemoFileStaysIntactUntilTheNewOneIsComplete) {
  const std::string path = Path("demos.h5");
  {
    DemoWriter w(path, "toy", "name: toy\n");
    w.Write(MarkedEpisode(1.0f));
    w.Finish(1, 0);
  }
  const std::string before = Bytes(path);
  {
    DemoWriter w(path, "toy", "name: toy\n");
    w.Write(MarkedEpisode(2.0f));
    EXPECT_EQ(Bytes(path), before);  // being rewritten: still the old file
    // destroyed without Finish: a failed recording
  }
  EXPECT_EQ(Bytes(path), before);
  EXPECT_EQ(Files(), std::vector<std::string>{"demos.h5"});
}

// ---- A full filesystem (a 2 MiB tmpfs; mounting needs root)

class FullDiskTest : public testing::ScratchDirTest {
 protected:
  void SetUp() override {
    ScratchDirTest::SetUp();
    mount_ = Path("tmpfs");
    fs::create_directories(mount_);
    if (::mount("tmpfs", mount_.c_str(), "tmpfs", 0, "size=2m") != 0) {
      mounted_ = false;
      GTEST_SKIP() << "cannot mount a 2 MiB tmpfs at " << mount_ << " (" << std::strerror(errno)
                   << "): the full-disk test needs root (CAP_SYS_ADMIN)";
    }
    mounted_ = true;
  }
  void TearDown() override {
    if (mounted_) ::umount2(mount_.c_str(), MNT_DETACH);
    ScratchDirTest::TearDown();
  }
  std::string mount_;
  bool mounted_ = false;
};

// 4 steps with 64x64 RGB images of noise (incompressible): about 48 KiB stored.
DemoEpisode BigEpisode() {
  DemoEpisode e = MarkedEpisode(1.0f);
  std::vector<uint8_t> image(64 * 64 * 3);
  uint32_t x = 1;
  for (int t = 0; t < 4; ++t) {
    for (uint8_t& v : image) v = static_cast<uint8_t>((x = x * 1664525u + 1013904223u) >> 24);
    e.AppendObs("rgb_front", {64, 64, 3}, image.data());
  }
  return e;
}

TEST_F(FullDiskTest, AFailedWriteKeepsTheOldFileAndTheProcessExitsNormally) {
  const std::string good = mount_ + "/good.h5";
  {
    DemoWriter w(good, "toy", "name: toy\n");
    w.Write(MarkedEpisode(1.0f));
    w.Finish(1, 0);
  }
  const std::string before = Bytes(good);
  {  // fill the filesystem but for 200 KiB: the new file (about 1.9 MiB) fails in the middle
    struct statvfs st {};
    ASSERT_EQ(::statvfs(mount_.c_str(), &st), 0);
    const std::size_t free_bytes = static_cast<std::size_t>(st.f_bavail) * st.f_frsize;
    ASSERT_GT(free_bytes, std::size_t{200} << 10);
    std::ofstream filler(mount_ + "/filler", std::ios::binary);
    const std::string bytes(free_bytes - (std::size_t{200} << 10), 'f');
    filler.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
  // In a child, so that its exit (HDF5's library shutdown in an atexit handler) is observed.
  EXPECT_EXIT(
      {
        int code = 1;
        try {
          DemoWriter w(good, "toy", "name: toy\n");
          for (int k = 0; k < 40; ++k) w.Write(BigEpisode());
          w.Finish(40, 0);
        } catch (const DataError& e) {
          code = std::string(e.what()).find(good) != std::string::npos ? 0 : 2;
        }
        std::exit(code);
      },
      ::testing::ExitedWithCode(0), "");
  EXPECT_EQ(Bytes(good), before);
  for (const auto& e : fs::directory_iterator(mount_)) {
    EXPECT_FALSE(e.path().string().ends_with(".tmp")) << e.path();
  }
}

}  // namespace
}  // namespace difftop
