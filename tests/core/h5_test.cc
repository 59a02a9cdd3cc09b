#include "core/h5.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/errors.h"
#include "tests/core/scratch_dir_testing.h"

namespace difftop::h5 {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::StartsWith;

using H5Test = difftop::testing::ScratchDirTest;

// The DataError message of `f()`, or "" if it did not throw one.
template <class F>
std::string ErrorOf(F f) {
  return difftop::testing::ErrorOf<DataError>(f);
}

TEST_F(H5Test, RoundTripsEveryTypeWithShape) {
  const std::string path = Path("a.h5");
  {
    File f = File::Create(path);
    f.Write<float>("f32", std::vector<float>{1.5f, -2.0f, 3.25f, 4.0f, 5.0f, 6.0f}, {2, 3});
    f.Write<double>("g/f64", std::vector<double>{0.1, 0.2}, {2});
    f.Write<int32_t>("g/h/i32", std::vector<int32_t>{-7}, {});
    f.Write<int64_t>("i64", std::vector<int64_t>{int64_t{1} << 40, -3}, {1, 2, 1});
    f.Write<uint8_t>("u8", std::vector<uint8_t>{0, 128, 255}, {3});
    f.Write<float>("empty", std::vector<float>{}, {0, 4});
  }
  File f = File::Open(path);
  const Array<float> a = f.Read<float>("f32", {2, 3});
  EXPECT_THAT(a.shape, ElementsAre(2, 3));
  EXPECT_THAT(a.data, ElementsAre(1.5f, -2.0f, 3.25f, 4.0f, 5.0f, 6.0f));
  EXPECT_THAT(f.Read<double>("/g/f64").data, ElementsAre(0.1, 0.2));
  const Array<int32_t> s = f.OpenGroup("g").Read<int32_t>("h/i32", {});
  EXPECT_TRUE(s.shape.empty());
  EXPECT_THAT(s.data, ElementsAre(-7));
  EXPECT_THAT(f.Read<int64_t>("i64", {-1, 2, 1}).data, ElementsAre(int64_t{1} << 40, -3));
  EXPECT_THAT(f.Read<uint8_t>("u8").data, ElementsAre(0, 128, 255));
  const Array<float> e = f.Read<float>("empty");
  EXPECT_THAT(e.shape, ElementsAre(0, 4));
  EXPECT_TRUE(e.data.empty());
  const DatasetInfo info = f.Info("i64");
  EXPECT_EQ(info.dtype, DType::kInt64);
  EXPECT_THAT(info.shape, ElementsAre(1, 2, 1));
}

TEST_F(H5Test, GroupsNestAndList) {
  const std::string path = Path("g.h5");
  {
    File f = File::Create(path);
    Group data = f.CreateGroup("data");
    for (int i = 0; i < 3; ++i) data.CreateGroup("demo_" + std::to_string(i) + "/obs");
    data.Write<float>("demo_0/actions", std::vector<float>(8, 0.0f), {2, 4});
    EXPECT_EQ(data.OpenGroup("demo_1/obs").path(), "/data/demo_1/obs");
    EXPECT_EQ(data.RequireGroup("demo_1").path(), "/data/demo_1");
    EXPECT_EQ(data.RequireGroup("demo_9/x").path(), "/data/demo_9/x");
  }
  const File f = File::Open(path);
  EXPECT_EQ(f.path(), "/");
  EXPECT_EQ(f.file_path(), path);
  EXPECT_THAT(f.OpenGroup("data").ListGroups(), ElementsAre("demo_0", "demo_1", "demo_2", "demo_9"));
  EXPECT_THAT(f.OpenGroup("/data/demo_0").ListChildren(), ElementsAre("actions", "obs"));
  EXPECT_THAT(f.OpenGroup("/data/demo_0").ListDatasets(), ElementsAre("actions"));
  EXPECT_TRUE(f.Exists("data/demo_0/actions"));
  EXPECT_TRUE(f.HasDataset("data/demo_0/actions"));
  EXPECT_FALSE(f.HasGroup("data/demo_0/actions"));
  EXPECT_TRUE(f.HasGroup("data/demo_2/obs"));
  EXPECT_FALSE(f.Exists("data/demo_7/obs"));
  EXPECT_FALSE(f.Exists("data/demo_0/actions/deeper"));
}

TEST_F(H5Test, CompressedChunkedImagesRoundTripAndReadRows) {
  const std::string path = Path("img.h5");
  const int64_t t = 5, h = 16, w = 12;
  std::vector<uint8_t> rgb(t * h * w * 3);
  for (std::size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>((i * 7) % 251);
  {
    File f = File::Create(path);
    f.Write<uint8_t>("rgb", rgb, {t, h, w, 3}, WriteOptions::Gzip(4));
    f.Write<uint8_t>("rgb_chunked", rgb, {t, h, w, 3}, WriteOptions::Gzip(1, {1, h, w, 3}));
  }
  const File f = File::Open(path);
  EXPECT_EQ(f.Read<uint8_t>("rgb", {t, h, w, 3}).data, rgb);
  const Array<uint8_t> rows = f.ReadRows<uint8_t>("rgb_chunked", 2, 2);
  EXPECT_THAT(rows.shape, ElementsAre(2, h, w, 3));
  EXPECT_EQ(rows.data, std::vector<uint8_t>(rgb.begin() + 2 * h * w * 3, rgb.begin() + 4 * h * w * 3));
  EXPECT_THAT(ErrorOf([&] { f.ReadRows<uint8_t>("rgb", 4, 2); }),
              HasSubstr("rgb: rows [4, 6) are out of range for shape (5, 16, 12, 3)"));
}

TEST_F(H5Test, AttributesAndText) {
  const std::string path = Path("attr.h5");
  {
    File f = File::Create(path);
    f.SetStringAttribute("env", "push_t");
    f.SetDoubleAttribute("dt", 0.1);
    f.SetIntAttribute("episodes", 12);
    f.SetIntAttribute("episodes", 13);  // replaces
    f.CreateGroup("data").SetStringAttribute("note", "ünïcode");
    f.WriteString("config", "a: 1\nb: [2, 3]\n");
  }
  const File f = File::Open(path);
  EXPECT_EQ(f.GetStringAttribute("env"), "push_t");
  EXPECT_EQ(f.GetDoubleAttribute("dt"), 0.1);
  EXPECT_EQ(f.GetIntAttribute("episodes"), 13);
  EXPECT_EQ(f.GetDoubleAttribute("episodes"), 13.0);
  EXPECT_EQ(f.OpenGroup("data").GetStringAttribute("note"), "ünïcode");
  EXPECT_TRUE(f.HasAttribute("dt"));
  EXPECT_FALSE(f.HasAttribute("nope"));
  EXPECT_THAT(f.ListAttributes(), ElementsAre("dt", "env", "episodes"));
  EXPECT_EQ(f.ReadString("config"), "a: 1\nb: [2, 3]\n");
  EXPECT_THAT(ErrorOf([&] { f.GetIntAttribute("dt"); }),
              HasSubstr(path + ": /@dt: attribute is not an integer"));
  EXPECT_THAT(ErrorOf([&] { f.GetDoubleAttribute("env"); }), HasSubstr("/@env: attribute is not a number"));
  EXPECT_THAT(ErrorOf([&] { f.GetStringAttribute("dt"); }),
              HasSubstr("/@dt: attribute is numeric, expected text"));
  EXPECT_THAT(ErrorOf([&] { f.GetStringAttribute("seed"); }),
              HasSubstr("/@seed: no such attribute; / it has: dt, env, episodes"));
  EXPECT_THAT(ErrorOf([&] { f.ReadString("data"); }), HasSubstr("/data: is a group, expected a dataset"));
}

TEST_F(H5Test, MissingFileIsADataError) {
  const std::string path = Path("nope.h5");
  const std::string e = ErrorOf([&] { File::Open(path); });
  EXPECT_THAT(e, StartsWith(path + ": /: no such file"));
}

TEST_F(H5Test, ForeignFileIsADataError) {
  const std::string path = Path("notes.txt");
  std::ofstream(path) << "this is a text file, not HDF5\n";
  EXPECT_THAT(ErrorOf([&] { File::Open(path); }), StartsWith(path + ": /: not an HDF5 file"));
  const std::string empty = Path("empty.h5");
  std::ofstream(empty).close();
  EXPECT_THAT(ErrorOf([&] { File::Open(empty); }), HasSubstr("the file is empty (0 bytes)"));
}

TEST_F(H5Test, TruncatedFileIsADataError) {
  const std::string path = Path("trunc.h5");
  {
    File f = File::Create(path);
    f.Write<float>("x", std::vector<float>(4096, 1.0f), {64, 64});
  }
  std::filesystem::resize_file(path, std::filesystem::file_size(path) / 2);
  const std::string e = ErrorOf([&] { File::Open(path).Read<float>("x"); });
  EXPECT_THAT(e, StartsWith(path + ": /: the file is truncated"));
  EXPECT_THAT(e, HasSubstr("write or copy it again"));
}

TEST_F(H5Test, MissingObjectsNameThePathAndTheSiblings) {
  const std::string path = Path("m.h5");
  {
    File f = File::Create(path);
    f.Write<float>("data/demo_0/actions", std::vector<float>{1, 2}, {2});
    f.CreateGroup("data/demo_1");
  }
  const File f = File::Open(path);
  EXPECT_THAT(ErrorOf([&] { f.Read<float>("data/demo_0/obs"); }),
              HasSubstr(path + ": /data/demo_0/obs: no such dataset; /data/demo_0 it has: actions"));
  EXPECT_THAT(
      ErrorOf([&] { f.OpenGroup("data/demo_3/obs"); }),
      HasSubstr("/data/demo_3/obs: no such group ('demo_3' is missing in /data); /data it has: demo_0, "
                "demo_1"));
  EXPECT_THAT(ErrorOf([&] { f.OpenGroup("data/demo_0/actions"); }),
              HasSubstr("/data/demo_0/actions: is a dataset, expected a group"));
  EXPECT_THAT(ErrorOf([&] { f.Read<float>("data/demo_0/actions/x"); }),
              HasSubstr("/data/demo_0/actions is a dataset, not a group"));
  EXPECT_THAT(ErrorOf([&] { f.Read<float>("data/demo_1"); }),
              HasSubstr("/data/demo_1: is a group, expected a dataset"));
}

TEST_F(H5Test, WrongTypeAndShapeAreDataErrors) {
  const std::string path = Path("t.h5");
  {
    File f = File::Create(path);
    f.Write<double>("obs", std::vector<double>(6, 0.0), {2, 3});
  }
  const File f = File::Open(path);
  EXPECT_THAT(
      ErrorOf([&] { f.Read<float>("obs"); }),
      HasSubstr("/obs: dataset has element type float64, expected float32 (write it with that type, e.g. "
                "numpy a.astype(np.float32))"));
  EXPECT_THAT(ErrorOf([&] {
                f.Read<double>("obs", {-1, 4});
              }),
              HasSubstr("/obs: dataset has shape (2, 3), expected (-1, 4) (-1 = any extent)"));
  EXPECT_THAT(ErrorOf([&] { f.Read<double>("obs", {6}); }),
              HasSubstr("dataset has shape (2, 3), expected (6,)"));
  EXPECT_NO_THROW(f.Read<double>("obs", {-1, 3}));
}

TEST_F(H5Test, WriteErrorsAreDataErrors) {
  const std::string path = Path("w.h5");
  File f = File::Create(path);
  f.Write<float>("x", std::vector<float>{1}, {1});
  EXPECT_THAT(ErrorOf([&] { f.Write<float>("x", std::vector<float>{1}, {1}); }),
              HasSubstr("/x: cannot write the dataset: the name already exists"));
  EXPECT_THAT(ErrorOf([&] {
                f.Write<float>("y", std::vector<float>{1, 2}, {3});
              }),
              HasSubstr("/y: cannot write 2 values as shape (3,) (3 values)"));
  EXPECT_THAT(ErrorOf([&] { f.Write<float>("x/z", std::vector<float>{1}, {1}); }),
              HasSubstr("/x/z: cannot create it: /x is a dataset, not a group"));
  EXPECT_THAT(ErrorOf([&] {
                f.Write<float>("c", std::vector<float>(4), {2, 2}, WriteOptions::Chunked({3, 2}));
              }),
              HasSubstr("chunk (3, 2) must lie within 1 and the shape (2, 2)"));
  EXPECT_THAT(ErrorOf([&] {
                f.Write<float>("c", std::vector<float>(4), {2, 2}, WriteOptions::Gzip(12));
              }),
              HasSubstr("gzip_level must be in [0, 9], got 12"));
  EXPECT_THAT(ErrorOf([&] { f.CreateGroup("x"); }),
              HasSubstr("/x: cannot create the group: it already exists"));
  EXPECT_THAT(ErrorOf([&] { File::Create(Path("no/such/dir/f.h5")); }), HasSubstr("does not exist"));
}

TEST_F(H5Test, ReadOnlyFileRefusesWrites) {
  const std::string path = Path("ro.h5");
  File::Create(path).Write<float>("x", std::vector<float>{1}, {1});
  {
    const File f = File::Open(path);
    const std::string e = ErrorOf([&] { f.Write<float>("y", std::vector<float>{1}, {1}); });
    EXPECT_THAT(e, StartsWith(path + ": /y: cannot write the dataset"));
  }
  File rw = File::Open(path, File::Mode::kReadWrite);
  rw.Write<float>("y", std::vector<float>{2}, {1});
  EXPECT_THAT(rw.Read<float>("y").data, ElementsAre(2.0f));
}

}  // namespace
}  // namespace difftop::h5
